//! Thin handlers: translate the HTTP request into an `api::Request`, call the shared
//! service, translate the answer back.

use axum::extract::rejection::PathRejection;
use axum::extract::{FromRequest, Path, State};
use axum::http::{HeaderName, HeaderValue, Method, StatusCode, Uri, header};
use axum::response::{IntoResponse, Response};
use serde_json::json;

use super::extract::{JsonBody, is_ndjson, media_type};
use super::problem::ProblemResponse;
use super::{AppState, json_response};
use crate::api::batch::{BatchRequest, BatchResponse};
use crate::api::{Op, Request, decode_slice};
use crate::error::{ApiError, ErrorKind};
use crate::plot::{self, PlotKind, PlotRequest, kind_names};

/// `POST /v1/{op}`.
pub async fn operation(
    State(app): State<AppState>,
    op: Op,
    JsonBody(body): JsonBody,
) -> Result<Response, ProblemResponse> {
    match answer_inline(&app, op, &body)? {
        Answer::Done(resp) => Ok(resp),
        // boxed: the future of a pool job (the request, its answer and the pool's states,
        // a few KB) would otherwise be part of this handler's future, which axum builds and
        // moves for every request, the light ones too (`perf`: a third of a c2d's memcpy)
        Answer::OnPool(req) => {
            let resp = Box::pin(app.service.run(req)).await?;
            Ok(super::json_response_sized(&resp, resp.json_size_hint()))
        }
    }
}

/// What [`answer_inline`] did with a request.
enum Answer {
    /// Answered (a light request, computed on the spot).
    Done(Response),
    /// Decoded; to be run on the compute pool (a `Request` is a pointer: its body is
    /// boxed already).
    OnPool(Request),
}

/// Decodes the body of `POST /v1/{op}`, records the span's fields, and answers a light
/// request on the spot. A plain function, so that none of its locals (the light answer,
/// the decoding's states) is kept in the handler's future.
fn answer_inline(app: &AppState, op: Op, body: &[u8]) -> Result<Answer, ApiError> {
    let req = Request::from_slice(op, body)?;
    let span = tracing::Span::current();
    // (a disabled span records nothing: the summary is not even made)
    if !span.is_disabled() {
        span.record("op", op.name());
        let summary = req.summary();
        if let Some(m) = summary.method {
            span.record("c2d_method", m.as_str());
        }
        if let Some(n) = summary.order {
            span.record("order", n);
        }
    }
    Ok(match app.service.run_light(&req) {
        Some(r) => {
            let resp = r?;
            Answer::Done(super::json_response_sized(&resp, resp.json_size_hint()))
        }
        None => Answer::OnPool(req),
    })
}

/// `POST /v1/plot/{kind}`: the body is the analysis request of the kind (`step`;
/// `frequency` for `bode` and `nyquist`; `analyze` for `pzmap`) with an optional `plot`
/// object; the answer an SVG picture, rendered on the compute pool.
pub async fn plot(
    State(app): State<AppState>,
    kind: Result<Path<String>, PathRejection>,
    JsonBody(body): JsonBody,
) -> Result<Response, ProblemResponse> {
    let name = kind.map(|Path(k)| k).unwrap_or_default();
    let kind = PlotKind::from_name(&name).ok_or_else(|| {
        ApiError::new(
            ErrorKind::NotFound,
            format!("no plot kind '{name}'; the kinds are {}", kind_names()),
        )
    })?;
    render_plot(app, kind, body).await
}

/// `POST /v1/plot/response`: the body is a `simulate` request with an optional `plot`
/// object (its own route: its body is not the `{kind}` route's).
pub async fn plot_response(
    State(app): State<AppState>,
    JsonBody(body): JsonBody,
) -> Result<Response, ProblemResponse> {
    render_plot(app, PlotKind::Response, body).await
}

/// A plot body of `kind` rendered on the compute pool and answered as SVG.
async fn render_plot(
    app: AppState,
    kind: PlotKind,
    body: bytes::Bytes,
) -> Result<Response, ProblemResponse> {
    let span = tracing::Span::current();
    span.record("op", kind.label());
    let req = PlotRequest::from_slice(kind, &body)?;
    if let Some(n) = req.request.summary().order {
        span.record("order", n);
    }
    let svg = app.service.plot(req).await?;
    let mut resp = (
        StatusCode::OK,
        [
            (
                header::CONTENT_TYPE,
                HeaderValue::from_static(plot::SVG_CONTENT_TYPE),
            ),
            (header::CACHE_CONTROL, HeaderValue::from_static("no-store")),
        ],
        svg,
    )
        .into_response();
    resp.headers_mut().insert(
        HeaderName::from_static("x-content-type-options"),
        HeaderValue::from_static("nosniff"),
    );
    Ok(resp)
}

/// `POST /v1/batch`: a JSON body `{"requests": [...]}` answers `{"results": [...]}`; an
/// NDJSON body (`application/x-ndjson`) streams one result line per input line.
pub async fn batch(
    State(app): State<AppState>,
    req: axum::extract::Request,
) -> Result<Response, ProblemResponse> {
    tracing::Span::current().record("op", "batch");
    if media_type(req.headers()).is_some_and(|mt| is_ndjson(&mt)) {
        let caller = super::guard::caller_of(req.extensions());
        return Ok(super::stream::batch_ndjson(app, caller, req).await);
    }
    let caller = super::guard::caller_of(req.extensions());
    let JsonBody(body) = JsonBody::from_request(req, &app).await?;
    let req: BatchRequest = decode_slice(&body)?;
    app.access.admit_items(&caller, req.requests.len() as u64)?;
    let results = app.service.batch(req.requests).await?;
    Ok(json_response(&BatchResponse { results }))
}

/// `POST /v1/echo`: parses the JSON body (a `serde_json::Value`, as the load benchmark's
/// bare baseline does) and answers the bytes it received, unchanged. The HTTP + JSON stack
/// with no computation: the load benchmark's no-op route, and a cheap end-to-end check.
pub async fn echo(JsonBody(body): JsonBody) -> Result<Response, ProblemResponse> {
    tracing::Span::current().record("op", "echo");
    // a valid body is read once, without path tracking (which only names a bad field)
    if crate::api::decode_fast::<serde_json::Value>(&body).is_none() {
        decode_slice::<serde_json::Value>(&body)?;
    }
    // (the received bytes themselves: unchanged byte for byte, and no second encoding)
    Ok((
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/json"),
        )],
        body,
    )
        .into_response())
}

/// `GET /healthz`: the process is alive.
pub async fn healthz() -> Response {
    json_response(&json!({"status": "ok"}))
}

/// `GET /readyz`: ready for traffic (503 while draining).
pub async fn readyz(State(app): State<AppState>) -> Response {
    if app.service.is_ready() {
        json_response(&json!({"ready": true}))
    } else {
        ProblemResponse(
            ApiError::new(
                ErrorKind::Unavailable,
                "the service is draining and takes no new work",
            )
            .retry_after(5),
        )
        .into_response()
    }
}

/// `GET /metrics`: Prometheus text exposition.
pub async fn metrics(State(app): State<AppState>) -> Response {
    let body = app.metrics.render();
    (
        StatusCode::OK,
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("text/plain; version=0.0.4"),
        )],
        body,
    )
        .into_response()
}

/// `GET /openapi.json`.
pub async fn openapi_json() -> Response {
    (
        StatusCode::OK,
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/json"),
        )],
        super::openapi::document_json(),
    )
        .into_response()
}

/// Unknown routes.
pub async fn not_found(uri: Uri) -> ProblemResponse {
    ProblemResponse(ApiError::new(
        ErrorKind::NotFound,
        format!(
            "no route {}; the operations are listed in /openapi.json",
            uri.path()
        ),
    ))
}

/// Known routes with the wrong method: a 405 problem (axum adds the `Allow` header of the
/// route to this response).
pub async fn method_not_allowed(method: Method, uri: Uri) -> ProblemResponse {
    ProblemResponse(ApiError::new(
        ErrorKind::MethodNotAllowed,
        format!(
            "{} does not accept {method}; the Allow header lists the methods it does (see /openapi.json)",
            uri.path()
        ),
    ))
}
