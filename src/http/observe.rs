//! What is observed of a request: one `http` span (method, route template, request id,
//! W3C trace id, op, c2d method, order, outcome, status, latency), the Prometheus metrics
//! `http_requests_total{route,status}` and `http_request_duration_seconds{route}`, and W3C
//! `traceparent` continuation (the trace id is kept, a new span id is answered). The
//! request frame ([`super::frame`]) calls these.

use std::time::Instant;

use axum::http::HeaderValue;
use axum::response::Response;

use super::problem::Outcome;

/// The route label of a request no route matched.
pub const UNMATCHED: &str = "unmatched";

/// A parsed W3C traceparent: `00-<32 hex trace id>-<16 hex parent id>-<2 hex flags>`.
pub fn parse_traceparent(v: &str) -> Option<(String, String)> {
    let parts: Vec<&str> = v.trim().split('-').collect();
    if parts.len() < 4
        || parts[0].len() != 2
        || parts[1].len() != 32
        || parts[2].len() != 16
        || parts[3].len() != 2
    {
        return None;
    }
    let hex = |s: &str| {
        s.chars()
            .all(|c| c.is_ascii_hexdigit() && !c.is_ascii_uppercase())
    };
    if !parts.iter().take(4).all(|p| hex(p))
        || parts[0] == "ff"
        || parts[1].chars().all(|c| c == '0')
        || parts[2].chars().all(|c| c == '0')
    {
        return None;
    }
    Some((parts[1].to_string(), parts[3].to_string()))
}

fn new_span_id() -> String {
    let u = uuid::Uuid::new_v4();
    u.simple().to_string()[..16].to_string()
}

/// `http_requests_total{route, status}` and `http_request_duration_seconds{route}`.
static HTTP_METRICS: crate::telemetry::RouteMetrics = crate::telemetry::RouteMetrics::new(
    "http_requests_total",
    "route",
    "status",
    "http_request_duration_seconds",
);

/// The `http` span of a request (its fields are evaluated only when the span is enabled:
/// nothing is formatted or copied for a disabled one).
pub(super) fn request_span(
    method: &axum::http::Method,
    route: &str,
    request_id: &str,
    trace_id: &str,
) -> tracing::Span {
    tracing::info_span!(
        "http",
        method = %method,
        route = %route,
        request_id = %request_id,
        trace_id = %trace_id,
        op = tracing::field::Empty,
        key = tracing::field::Empty,
        c2d_method = tracing::field::Empty,
        order = tracing::field::Empty,
        outcome = tracing::field::Empty,
        status = tracing::field::Empty,
        latency_ms = tracing::field::Empty,
    )
}

/// The end of a request: outcome, status and latency into its span, one event (a warning
/// for a 5xx), the continued `traceparent`, and the route metrics.
pub(super) fn finish(
    span: &tracing::Span,
    route: &str,
    trace: Option<&(String, String)>,
    start: Instant,
    resp: &mut Response,
) {
    let status = resp.status();
    let outcome = resp
        .extensions()
        .get::<Outcome>()
        .map(|o| o.0)
        .unwrap_or(if status.as_u16() < 400 { "ok" } else { "error" });
    let elapsed = start.elapsed();
    if !span.is_disabled() {
        span.record("outcome", outcome);
        span.record("status", status.as_u16());
        span.record("latency_ms", elapsed.as_secs_f64() * 1e3);
    }
    span.in_scope(|| {
        if status.as_u16() >= 500 {
            tracing::warn!("request done");
        } else {
            tracing::info!("request done");
        }
    });
    if let Some((tid, flags)) = trace
        && let Ok(v) = HeaderValue::from_str(&format!("00-{tid}-{}-{flags}", new_span_id()))
    {
        resp.headers_mut().insert(super::TRACEPARENT, v);
    }
    HTTP_METRICS.record(route, status.as_str(), elapsed.as_secs_f64());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn traceparent_parsing() {
        let v = "00-4bf92f3577b34da6a3ce929d0e0e4736-00f067aa0ba902b7-01";
        assert_eq!(
            parse_traceparent(v),
            Some(("4bf92f3577b34da6a3ce929d0e0e4736".into(), "01".into()))
        );
        assert_eq!(parse_traceparent("00-0000-00f067aa0ba902b7-01"), None);
        assert_eq!(
            parse_traceparent("00-00000000000000000000000000000000-00f067aa0ba902b7-01"),
            None
        );
    }
}
