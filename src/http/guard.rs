//! The access check: API keys on `/v1/*` (and `/metrics` when it has its own key),
//! per-caller request rate limits; the caller goes into the span (`key`), a metric
//! (`pulso_requests_by_key_total`), and the request extensions (job ownership).

use std::net::SocketAddr;

use axum::extract::Request;
use axum::http::{HeaderValue, header};
use axum::response::{IntoResponse, Response};

use super::AppState;
use super::problem::ProblemResponse;
use crate::access::Caller;
use crate::error::{ApiError, ErrorKind};

/// The client's address, set on each request by the accept loop when the access check
/// reads it ([`crate::access::Access::reads_peer`]).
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

/// The access check of one request, run by the request frame ([`super::frame`]) inside
/// the request's span: `/metrics` needs its key when it has one; `/v1/*` needs an API key
/// when keys are on and passes the caller's request rate limit; the caller goes into the
/// span (`key`) and the request extensions. Other paths pass untouched. A refusal is the
/// response to answer.
pub fn admit(app: &AppState, req: &mut Request) -> Result<(), Response> {
    let path = req.uri().path();
    let authz = req
        .headers()
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok());
    if path == "/metrics" {
        return app.access.metrics_allowed(authz).map_err(refuse);
    }
    if !path.starts_with("/v1/") {
        return Ok(());
    }
    let peer = req.extensions().get::<PeerAddr>().map(|p| p.0.ip());
    let caller = match app.access.authenticate(authz, peer) {
        Ok(c) => c,
        Err(e) => {
            metrics::counter!("pulso_unauthenticated_total", "door" => "http").increment(1);
            return Err(refuse(e));
        }
    };
    let span = tracing::Span::current();
    if !span.is_disabled() {
        span.record("key", caller.metric_label());
    }
    if let Err(e) = app.access.admit_request(&caller) {
        metrics::counter!("pulso_rate_limited_total", "door" => "http", "key" => caller.metric_label().to_string())
            .increment(1);
        return Err(refuse(e));
    }
    if app.access.keys_required() {
        metrics::counter!("pulso_requests_by_key_total", "door" => "http", "key" => caller.label.clone())
            .increment(1);
    }
    // an anonymous caller without a rate-limit bucket is what `caller_of` answers for a
    // request without one: not stored (the extension map is then one entry smaller)
    if caller != Caller::default() {
        req.extensions_mut().insert(caller);
    }
    Ok(())
}

/// The caller of a request that passed the guard (anonymous when it did not run).
pub fn caller_of(ext: &axum::http::Extensions) -> Caller {
    ext.get::<Caller>().cloned().unwrap_or_default()
}
