//! `pulso.v1.AnalysisService`: each unary handler converts the message in
//! ([`super::convert`]), calls [`Service::run_op`] (or [`Service::batch`]) and converts the
//! answer out; an [`ApiError`] becomes a status through [`super::status`].
//! `BatchStream` is a spawned producer task that reads the inbound stream, runs up to
//! [`STREAM_PARALLELISM`] items at once through [`Service::item`] and sends their results,
//! in input order, through a bounded channel of [`STREAM_BUFFER`] results (back-pressure
//! on a slow reader); per-item errors travel as data (`ok: false`), and only a failure of
//! the inbound stream itself ends the call with an error status.
//!
//! Every call runs in the frame of [`super::call`] (request id, span, metrics), with
//! `method` the full gRPC path (`/pulso.v1.AnalysisService/C2d`). For `BatchStream` the
//! metrics are recorded when the stream ends, over its whole life.
//! The handler of each operation is generated from the registry
//! ([`crate::api::registry`]).

use std::future::Future;
use std::sync::Arc;

use futures_util::StreamExt;
use serde_json::Value;
use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tonic::{Code, Status, Streaming};
use tracing::Instrument;

use super::call::{Call, caller_of, set_request_id, unary};
use super::convert::{batch_item_to_json, batch_result_to_pb, failed_item, value_to_json};
use super::pb;
use super::pb::analysis_service_server::AnalysisService;
use super::status::code_name;
use crate::access::Access;
use crate::api::{self, Operation};
use crate::error::ApiError;
use crate::service::Service;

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

impl Analysis {
    /// The frame of every unary call ([`unary`]) over this service.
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
        let service = self.service.clone();
        unary(method, op, request, |_, msg| work(service, msg)).await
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
            if let Some(r) = svc.run_op_light::<O>(&req) {
                return Ok(r?.into());
            }
            Ok(svc.run_op::<O>(req).await?.into())
        })
        .await
    }
}

/// One streamed item: converted, run, converted back (errors as data).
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
            let svg = svc.plot(req).await?;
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
        let span = call.span().clone();
        let request_id = call.request_id().to_string();
        tokio::spawn(
            async move {
                let results = inbound
                    .map(|item| {
                        let service = service.clone();
                        // each item waits for one of the caller's item tokens: the stream
                        // slows to its rate limit
                        let admitted = {
                            let (access, caller) = (access.clone(), caller.clone());
                            async move { access.wait_for_items(&caller, 1).await }
                        };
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
