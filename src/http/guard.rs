//! The access middleware: API keys on `/v1/*` (and `/metrics` when it has its own key),
//! per-caller request rate limits; the caller goes into the span (`key`), a metric
//! (`pulso_requests_by_key_total`), and the request extensions (job ownership).

use std::net::SocketAddr;

use axum::extract::{Request, State};
use axum::http::{HeaderValue, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

use super::AppState;
use super::jobs::Owner;
use super::problem::ProblemResponse;
use crate::access::Caller;
use crate::error::{ApiError, ErrorKind};

/// The client's address, set per connection by the accept loop.
#[derive(Clone, Copy, Debug)]
pub struct PeerAddr(pub SocketAddr);

fn refuse(e: ApiError) -> Response {
    let challenge = e.kind == ErrorKind::Unauthenticated;
    let mut resp = ProblemResponse(e).into_response();
    if challenge {
        resp.headers_mut().insert(
            header::WWW_AUTHENTICATE,
            HeaderValue::from_static("Bearer realm=\"pulso\""),
        );
    }
    resp
}

/// The middleware.
pub async fn guard(State(app): State<AppState>, mut req: Request, next: Next) -> Response {
    let path = req.uri().path();
    let authz = req
        .headers()
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok());
    if path == "/metrics" {
        return match app.access.metrics_allowed(authz) {
            Ok(()) => next.run(req).await,
            Err(e) => refuse(e),
        };
    }
    if !path.starts_with("/v1/") {
        return next.run(req).await;
    }
    let peer = req.extensions().get::<PeerAddr>().map(|p| p.0.ip());
    let caller = match app.access.authenticate(authz, peer) {
        Ok(c) => c,
        Err(e) => {
            metrics::counter!("pulso_unauthenticated_total", "door" => "http").increment(1);
            return refuse(e);
        }
    };
    tracing::Span::current().record("key", caller.metric_label());
    if let Err(e) = app.access.admit_request(&caller) {
        metrics::counter!("pulso_rate_limited_total", "door" => "http", "key" => caller.metric_label().to_string())
            .increment(1);
        return refuse(e);
    }
    if app.access.keys_required() {
        metrics::counter!("pulso_requests_by_key_total", "door" => "http", "key" => caller.label.clone())
            .increment(1);
    }
    req.extensions_mut().insert(Owner(caller.label.clone()));
    req.extensions_mut().insert(caller);
    next.run(req).await
}

/// The caller of a request that passed the guard (anonymous when it did not run).
pub fn caller_of(ext: &axum::http::Extensions) -> Caller {
    ext.get::<Caller>().cloned().unwrap_or_default()
}
