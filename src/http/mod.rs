//! The HTTP/JSON door (axum 0.8): a small router of thin handlers over [`Service`], problem
//! details for every error, request ids, an access span per request, Prometheus metrics,
//! health and readiness, the OpenAPI document, SVG plots (`/v1/plot/{kind}`) and the
//! playground page (`/`, `/static/{file}`).

pub mod assignments;
pub mod contract;
pub mod extract;
pub mod frame;
pub mod guard;
pub mod handlers;
pub mod jobs;
pub mod observe;
pub mod openapi;
pub mod playground;
pub mod problem;
pub mod stream;

use std::sync::Arc;
use std::time::Duration;

use axum::Router;
use axum::http::{HeaderName, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use metrics_exporter_prometheus::PrometheusHandle;

use crate::api::Op;
use crate::error::{ApiError, ErrorKind};
use crate::service::Service;
use problem::ProblemResponse;

/// Limits of the HTTP door itself.
#[derive(Clone, Debug)]
pub struct HttpSettings {
    /// Largest accepted body (bytes).
    pub max_body_bytes: usize,
    /// Time allowed to receive a body.
    pub body_timeout: Duration,
}

impl Default for HttpSettings {
    fn default() -> Self {
        HttpSettings {
            max_body_bytes: 8 * 1024 * 1024,
            body_timeout: Duration::from_secs(30),
        }
    }
}

/// What the handlers share (built once; reached through [`AppState`]).
pub struct AppParts {
    /// The shared service.
    pub service: Service,
    /// Door settings.
    pub http: Arc<HttpSettings>,
    /// The Prometheus registry's renderer.
    pub metrics: PrometheusHandle,
    /// The async jobs (None: the job routes answer 503).
    pub jobs: Option<crate::jobs::Jobs>,
    /// API keys and rate limits.
    pub access: Arc<crate::access::Access>,
}

/// Shared state of the handlers: one `Arc`, so the clones axum makes per request (the
/// `State` extractor, the middleware) are one reference count, not one per part (the
/// parts' reference counts were 2 % of the server's time under load, bouncing between
/// the two cores' caches).
#[derive(Clone)]
pub struct AppState(Arc<AppParts>);

impl AppState {
    /// The state of these parts.
    pub fn new(parts: AppParts) -> AppState {
        AppState(Arc::new(parts))
    }
}

impl std::ops::Deref for AppState {
    type Target = AppParts;
    fn deref(&self) -> &AppParts {
        &self.0
    }
}

/// The request-id header.
pub const REQUEST_ID: HeaderName = HeaderName::from_static("x-request-id");

/// The W3C trace-context header (a parsed name: a lookup by `&str` parses it every time).
pub const TRACEPARENT: HeaderName = HeaderName::from_static("traceparent");

/// The router with every route and layer.
pub fn router(state: AppState) -> Router {
    let mut r = Router::new();
    for &op in Op::ALL {
        r = r.route(
            &op.route(),
            post(
                move |s: axum::extract::State<AppState>, b: extract::JsonBody| {
                    handlers::operation(s, op, b)
                },
            ),
        );
    }
    r.route("/v1/plot/{kind}", post(handlers::plot))
        .route("/v1/plot/response", post(handlers::plot_response))
        .route("/", get(playground::index))
        .route("/static/{file}", get(playground::static_file))
        .route("/v1/batch", post(handlers::batch))
        .route("/v1/assignments/grade", post(assignments::grade))
        .route("/v1/assignments/sheet", post(assignments::sheet))
        .route("/v1/assignments/key", post(assignments::key))
        .route("/v1/echo", post(handlers::echo))
        .route("/v1/jobs", post(jobs::submit))
        .route("/v1/jobs/{id}", get(jobs::get).delete(jobs::delete))
        .route("/v1/jobs/{id}/cancel", post(jobs::cancel))
        .route("/v1/jobs/{id}/results", get(jobs::results))
        .route("/healthz", get(handlers::healthz))
        .route("/readyz", get(handlers::readyz))
        .route("/metrics", get(handlers::metrics))
        .route("/openapi.json", get(handlers::openapi_json))
        .fallback(handlers::not_found)
        .method_not_allowed_fallback(handlers::method_not_allowed)
        .with_state(state.clone())
        .layer(frame::FrameLayer::new(state))
}

/// The 500 problem answered when a handler panics (the process keeps serving).
pub fn panic_response(_err: Box<dyn std::any::Any + Send + 'static>) -> Response {
    tracing::error!("a handler panicked");
    ProblemResponse(ApiError::new(
        ErrorKind::Internal,
        "the service hit a bug while handling this request; it has been logged",
    ))
    .into_response()
}

/// A JSON 200 response (no outcome extension: the request frame reads a success as "ok").
pub fn json_response<T: serde::Serialize>(value: &T) -> Response {
    json_response_sized(value, 1024)
}

/// As [`json_response`], with the expected body size (large arrays: no regrowth).
pub fn json_response_sized<T: serde::Serialize>(value: &T, size_hint: usize) -> Response {
    let mut body = Vec::with_capacity(size_hint);
    match crate::api::json_out::write_json(&mut body, value) {
        Ok(()) => (
            StatusCode::OK,
            [(
                header::CONTENT_TYPE,
                HeaderValue::from_static("application/json"),
            )],
            body,
        )
            .into_response(),
        Err(e) => ProblemResponse(ApiError::new(
            ErrorKind::Internal,
            format!("the response could not be encoded: {e}"),
        ))
        .into_response(),
    }
}
