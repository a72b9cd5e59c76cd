//! The frame of every gRPC call: the request id of metadata `x-request-id` (reused when sent
//! and sane — visible ASCII, at most [`MAX_REQUEST_ID_LEN`] characters — else a new UUIDv4)
//! echoed in the response metadata (also on errors); a `grpc` span with `method`, `op`,
//! `request_id`, `outcome`, `latency_ms`; the counter `grpc_requests_total{method,code}` and
//! the histogram `grpc_request_duration_seconds{method}`.

use std::future::Future;
use std::time::Instant;

use tonic::metadata::{MetadataMap, MetadataValue};
use tonic::{Code, Status};
use tracing::Instrument;

use super::status::{code_name, to_status};
use crate::access::Caller;
use crate::error::ApiError;

/// The metadata key of the request id.
pub const REQUEST_ID: &str = "x-request-id";

/// Longest request id reused from the caller; longer ones are replaced.
pub const MAX_REQUEST_ID_LEN: usize = 128;

/// The caller's request id if sane, else a new UUIDv4.
fn request_id(metadata: &MetadataMap) -> String {
    metadata
        .get(REQUEST_ID)
        .and_then(|v| v.to_str().ok())
        .filter(|s| {
            !s.is_empty()
                && s.len() <= MAX_REQUEST_ID_LEN
                && s.bytes().all(|b| b.is_ascii_graphic())
        })
        .map(str::to_owned)
        .unwrap_or_else(|| {
            // encoded into a buffer: `to_string` goes through the formatting machinery
            let mut buf = [0u8; uuid::fmt::Hyphenated::LENGTH];
            uuid::Uuid::new_v4()
                .hyphenated()
                .encode_lower(&mut buf)
                .to_owned()
        })
}

pub(crate) fn set_request_id(metadata: &mut MetadataMap, id: &str) {
    if let Ok(v) = MetadataValue::try_from(id) {
        metadata.insert(REQUEST_ID, v);
    }
}

/// `grpc_requests_total{method, code}` and `grpc_request_duration_seconds{method}`.
static GRPC_METRICS: crate::telemetry::RouteMetrics = crate::telemetry::RouteMetrics::new(
    "grpc_requests_total",
    "method",
    "code",
    "grpc_request_duration_seconds",
);

/// One call's telemetry: its id, span and start.
pub(crate) struct Call {
    method: &'static str,
    request_id: String,
    span: tracing::Span,
    start: Instant,
}

impl Call {
    /// The call's request id.
    pub(crate) fn request_id(&self) -> &str {
        &self.request_id
    }

    /// The call's span.
    pub(crate) fn span(&self) -> &tracing::Span {
        &self.span
    }

    pub(crate) fn begin(method: &'static str, op: &'static str, metadata: &MetadataMap) -> Call {
        let request_id = request_id(metadata);
        let span = tracing::info_span!(
            "grpc",
            method,
            op,
            request_id = %request_id,
            outcome = tracing::field::Empty,
            latency_ms = tracing::field::Empty,
        );
        Call {
            method,
            request_id,
            span,
            start: Instant::now(),
        }
    }

    /// Records the end: span fields, one event, the metrics.
    pub(crate) fn finish(&self, code: Code, outcome: &str) {
        let elapsed = self.start.elapsed();
        let latency_ms = elapsed.as_secs_f64() * 1e3;
        self.span.record("outcome", outcome);
        self.span.record("latency_ms", latency_ms);
        self.span.in_scope(|| {
            if matches!(code, Code::Internal | Code::Unknown | Code::DataLoss) {
                tracing::error!(code = code_name(code), "grpc call failed");
            } else {
                tracing::info!(code = code_name(code), "grpc call");
            }
        });
        GRPC_METRICS.record(self.method, code_name(code), elapsed.as_secs_f64());
    }
}

/// The caller the access interceptor put into the request (anonymous without one).
pub(crate) fn caller_of<T>(request: &tonic::Request<T>) -> Caller {
    request
        .extensions()
        .get::<Caller>()
        .cloned()
        .unwrap_or_default()
}

/// Runs one unary call inside its frame: `work` gets the caller and the message; its answer
/// goes out with the request id, its error as the mapped status.
pub(crate) async fn unary<P, R, F, Fut>(
    method: &'static str,
    op: &'static str,
    request: tonic::Request<P>,
    work: F,
) -> Result<tonic::Response<R>, Status>
where
    F: FnOnce(Caller, P) -> Fut,
    Fut: Future<Output = Result<R, ApiError>>,
{
    let call = Call::begin(method, op, request.metadata());
    let caller = caller_of(&request);
    let result = work(caller, request.into_inner())
        .instrument(call.span.clone())
        .await;
    match result {
        Ok(r) => {
            call.finish(Code::Ok, "ok");
            let mut resp = tonic::Response::new(r);
            set_request_id(resp.metadata_mut(), &call.request_id);
            Ok(resp)
        }
        Err(e) => {
            let mut status = to_status(&e);
            call.finish(status.code(), e.kind.code());
            set_request_id(status.metadata_mut(), &call.request_id);
            Err(status)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn request_ids_are_reused_when_sane() {
        let mut m = MetadataMap::new();
        m.insert(REQUEST_ID, MetadataValue::from_static("abc-123"));
        assert_eq!(request_id(&m), "abc-123");
        let mut long = MetadataMap::new();
        let s = "x".repeat(MAX_REQUEST_ID_LEN + 1);
        long.insert(REQUEST_ID, MetadataValue::try_from(s.as_str()).unwrap());
        let fresh = request_id(&long);
        assert!(uuid::Uuid::parse_str(&fresh).is_ok());
        assert!(uuid::Uuid::parse_str(&request_id(&MetadataMap::new())).is_ok());
    }
}
