//! `pulso.v1.AnalysisService`: each unary handler converts the message in
//! ([`super::convert`]), calls [`Service::run`] (or [`Service::batch`]) and converts the
//! answer out; an [`ApiError`] becomes a status through [`super::status`].
//! `BatchStream` is a spawned producer task that reads the inbound stream, runs up to
//! [`STREAM_PARALLELISM`] items at once through [`Service::item`] and sends their results,
//! in input order, through a bounded channel of [`STREAM_BUFFER`] results (back-pressure
//! on a slow reader); per-item errors travel as data (`ok: false`), and only a failure of
//! the inbound stream itself ends the call with an error status.
//!
//! Every call: the request id of metadata `x-request-id` (reused when sent and sane —
//! visible ASCII, at most [`MAX_REQUEST_ID_LEN`] characters — else a new UUIDv4) is echoed
//! in the response metadata (headers, also on errors); a `grpc` span with fields `method`,
//! `op`, `request_id`, `outcome`, `latency_ms`; the counter
//! `grpc_requests_total{method,code}` and the histogram
//! `grpc_request_duration_seconds{method}`, with `method` the full gRPC path
//! (`/pulso.v1.AnalysisService/C2d`) and `code` the canonical status name (`OK`,
//! `INVALID_ARGUMENT`, ...). For `BatchStream` they are recorded when the stream ends,
//! over its whole life.

use std::future::Future;
use std::sync::Arc;
use std::time::{Duration, Instant};

use futures_util::StreamExt;
use serde_json::Value;
use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tonic::metadata::{MetadataMap, MetadataValue};
use tonic::{Code, Status, Streaming};
use tracing::Instrument;

use super::convert::{batch_item_to_json, batch_result_to_pb, failed_item, value_to_json};
use super::pb;
use super::pb::analysis_service_server::AnalysisService;
use super::status::{code_name, to_status};
use crate::access::{Access, Caller};
use crate::api::{self, Operation};
use crate::error::ApiError;
use crate::service::Service;

/// The metadata key of the request id.
pub const REQUEST_ID: &str = "x-request-id";

/// Longest request id reused from the caller; longer ones are replaced.
pub const MAX_REQUEST_ID_LEN: usize = 128;

/// Results buffered between the `BatchStream` producer and the HTTP/2 stream.
pub const STREAM_BUFFER: usize = 16;

/// Items of one `BatchStream` computed at once (results still leave in input order).
pub const STREAM_PARALLELISM: usize = 4;

/// The full gRPC paths of the methods: the `method` label of the metrics and spans.
pub mod methods {
    macro_rules! path {
        ($name:literal) => {
            concat!("/pulso.v1.AnalysisService/", $name)
        };
    }
    /// The path of an operation's method (its registry variant name).
    macro_rules! op_path {
        ($variant:ident) => {
            concat!("/pulso.v1.AnalysisService/", stringify!($variant))
        };
    }
    pub(crate) use op_path;
    /// `Batch`.
    pub const BATCH: &str = path!("Batch");
    /// `BatchStream`.
    pub const BATCH_STREAM: &str = path!("BatchStream");
    /// `Plot`.
    pub const PLOT: &str = path!("Plot");
}

/// The AnalysisService implementation over the shared [`Service`].
#[derive(Clone)]
pub struct Analysis {
    service: Service,
    access: Arc<Access>,
}

impl Analysis {
    /// A handler set over `service`, with the access policy's item rate limit for `Batch`
    /// and `BatchStream` (the interceptor has counted the request itself).
    pub fn new(service: Service, access: Arc<Access>) -> Self {
        Analysis { service, access }
    }
}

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
        .unwrap_or_else(|| uuid::Uuid::new_v4().to_string())
}

pub(crate) fn set_request_id(metadata: &mut MetadataMap, id: &str) {
    if let Ok(v) = MetadataValue::try_from(id) {
        metadata.insert(REQUEST_ID, v);
    }
}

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
        metrics::counter!("grpc_requests_total", "method" => self.method, "code" => code_name(code))
            .increment(1);
        metrics::histogram!("grpc_request_duration_seconds", "method" => self.method)
            .record(elapsed.as_secs_f64());
    }
}

impl Analysis {
    /// The frame of every unary call: request id, span, metrics; `work` does the
    /// conversion and the computation.
    async fn unary<P, R, F, Fut>(
        &self,
        method: &'static str,
        op: &'static str,
        request: tonic::Request<P>,
        work: F,
    ) -> Result<tonic::Response<R>, Status>
    where
        F: FnOnce(Service, P) -> Fut,
        Fut: Future<Output = Result<R, ApiError>>,
    {
        let call = Call::begin(method, op, request.metadata());
        let msg = request.into_inner();
        let result = work(self.service.clone(), msg)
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
}

impl Analysis {
    /// The handler of every operation `O`: the message converted in, [`Service::run_op`],
    /// the answer converted out.
    async fn operation<O, P, R>(
        &self,
        method: &'static str,
        request: tonic::Request<P>,
    ) -> Result<tonic::Response<R>, Status>
    where
        O: Operation,
        O::Request: TryFrom<P, Error = ApiError>,
        R: From<O::Response>,
        P: Send + 'static,
    {
        self.unary(method, O::NAME, request, |svc, msg| async move {
            let req = O::Request::try_from(msg)?;
            Ok(svc.run_op::<O>(req).await?.into())
        })
        .await
    }
}

/// One streamed item: converted, run, converted back (errors as data).
/// The caller the access interceptor put into the request (anonymous without one).
fn caller_of<T>(request: &tonic::Request<T>) -> Caller {
    request
        .extensions()
        .get::<Caller>()
        .cloned()
        .unwrap_or_default()
}

/// Waits for one item of the caller's item budget (as the HTTP NDJSON stream does): a
/// refusal with a retry time waits that long (at most 5 s at a time); one without (the
/// limit can never admit it) is the item's error.
async fn admit_item(access: Arc<Access>, caller: Caller) -> Result<(), ApiError> {
    loop {
        match access.admit_items(&caller, 1) {
            Ok(()) => return Ok(()),
            Err(e) => match e.retry_after {
                Some(s) => tokio::time::sleep(Duration::from_secs(s.clamp(1, 5))).await,
                None => return Err(e),
            },
        }
    }
}

async fn stream_item(service: &Service, item: pb::BatchItem) -> pb::BatchResult {
    match batch_item_to_json(item) {
        Ok(v) => batch_result_to_pb(service.item(v).await),
        Err((id, e)) => failed_item(id, &e),
    }
}

/// The AnalysisService impl: one generated handler per row of the registry, plus the
/// batch, stream and plot calls.
macro_rules! analysis_service {
    ($($variant:ident $module:ident $req:ident $resp:ident,)*) => {
        #[tonic::async_trait]
        impl AnalysisService for Analysis {
            $(
                async fn $module(
                    &self,
                    request: tonic::Request<pb::$req>,
                ) -> Result<tonic::Response<pb::$resp>, Status> {
                    self.operation::<api::$module::$variant, _, _>(
                        methods::op_path!($variant),
                        request,
                    )
                    .await
                }
            )*

            async fn batch(
                &self,
                request: tonic::Request<pb::BatchRequest>,
            ) -> Result<tonic::Response<pb::BatchResponse>, Status> {
                self.batch_call(request).await
            }

            async fn plot(
                &self,
                request: tonic::Request<pb::PlotRequest>,
            ) -> Result<tonic::Response<pb::PlotResponse>, Status> {
                self.plot_call(request).await
            }

            type BatchStreamStream = ReceiverStream<Result<pb::BatchResult, Status>>;

            async fn batch_stream(
                &self,
                request: tonic::Request<Streaming<pb::BatchItem>>,
            ) -> Result<tonic::Response<Self::BatchStreamStream>, Status> {
                self.batch_stream_call(request).await
            }
        }
    };
}

api::for_each_operation!(analysis_service);

/// The calls that are not one operation.
impl Analysis {
    async fn batch_call(
        &self,
        request: tonic::Request<pb::BatchRequest>,
    ) -> Result<tonic::Response<pb::BatchResponse>, Status> {
        let caller = caller_of(&request);
        let access = self.access.clone();
        self.unary(methods::BATCH, "batch", request, |svc, msg| async move {
            let n = msg.requests.len();
            access.admit_items(&caller, n as u64)?;
            // items that cannot be converted keep their place (a null placeholder, which
            // the batch runs as a cheap error) and get their own error result
            let mut lines = Vec::with_capacity(n);
            let mut failed = Vec::with_capacity(n);
            for item in msg.requests {
                match batch_item_to_json(item) {
                    Ok(v) => {
                        lines.push(v);
                        failed.push(None);
                    }
                    Err((id, e)) => {
                        lines.push(Value::Null);
                        failed.push(Some(failed_item(id, &e)));
                    }
                }
            }
            let results = svc.batch(lines).await?;
            Ok(pb::BatchResponse {
                results: results
                    .into_iter()
                    .zip(failed)
                    .map(|(r, f)| f.unwrap_or_else(|| batch_result_to_pb(r)))
                    .collect(),
            })
        })
        .await
    }

    async fn plot_call(
        &self,
        request: tonic::Request<pb::PlotRequest>,
    ) -> Result<tonic::Response<pb::PlotResponse>, Status> {
        self.unary(methods::PLOT, "plot", request, |svc, msg| async move {
            let req = crate::plot::PlotRequest::try_from(msg)?;
            let svg = crate::plot::render_on(&svc, req).await?;
            Ok(pb::PlotResponse {
                svg: svg.into_bytes(),
                content_type: crate::plot::SVG_CONTENT_TYPE.to_string(),
            })
        })
        .await
    }

    async fn batch_stream_call(
        &self,
        request: tonic::Request<Streaming<pb::BatchItem>>,
    ) -> Result<tonic::Response<ReceiverStream<Result<pb::BatchResult, Status>>>, Status> {
        let call = Call::begin(methods::BATCH_STREAM, "batch", request.metadata());
        let caller = caller_of(&request);
        let inbound = request.into_inner();
        let (tx, rx) = mpsc::channel(STREAM_BUFFER);
        let service = self.service.clone();
        let access = self.access.clone();
        let span = call.span.clone();
        let request_id = call.request_id.clone();
        tokio::spawn(
            async move {
                let results = inbound
                    .map(|item| {
                        let service = service.clone();
                        // each item waits for one of the caller's item tokens: the stream
                        // slows to its rate limit
                        let admitted = admit_item(access.clone(), caller.clone());
                        async move {
                            let item = item?;
                            Ok::<_, Status>(match admitted.await {
                                Ok(()) => stream_item(&service, item).await,
                                Err(e) => {
                                    let id = item
                                        .id
                                        .and_then(|v| value_to_json(v, "/id").ok())
                                        .unwrap_or(Value::Null);
                                    failed_item(id, &e)
                                }
                            })
                        }
                    })
                    .buffered(STREAM_PARALLELISM);
                futures_util::pin_mut!(results);
                let (mut code, mut outcome) = (Code::Ok, "ok".to_string());
                let mut items = 0u64;
                while let Some(r) = results.next().await {
                    let failed = match &r {
                        Ok(_) => None,
                        Err(s) => Some(s.code()),
                    };
                    if tx.send(r).await.is_err() {
                        // the client went away
                        code = Code::Cancelled;
                        outcome = "cancelled".into();
                        break;
                    }
                    if let Some(c) = failed {
                        code = c;
                        outcome = code_name(c).to_ascii_lowercase();
                        break;
                    }
                    items += 1;
                }
                tracing::debug!(items, "batch stream ended");
                call.finish(code, &outcome);
            }
            .instrument(span),
        );
        let mut resp = tonic::Response::new(ReceiverStream::new(rx));
        set_request_id(resp.metadata_mut(), &request_id);
        Ok(resp)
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
