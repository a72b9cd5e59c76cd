//! The gRPC door: `pulso.v1.AnalysisService` (tonic/prost), `grpc.health.v1.Health` and
//! server reflection (`grpc.reflection.v1` and `v1alpha`) on one listener.
//!
//! Like every door it only translates: [`convert`] turns the generated [`pb`] messages
//! into the transport-neutral `api` requests (naming a bad field by its JSON pointer) and
//! the responses back, [`analysis`] calls [`Service::run`] / [`Service::batch`] /
//! [`Service::item`], and [`status`] maps an [`crate::error::ApiError`] to a
//! [`tonic::Status`] exhaustively.
//!
//! Start it with [`serve`] (health follows [`Service::is_ready`]) or [`serve_with_health`]
//! (the caller keeps a [`HealthReporter`] and flips it with [`set_health`] when draining):
//!
//! ```no_run
//! # async fn demo() -> Result<(), Box<dyn std::error::Error>> {
//! use pulso::service::{Service, ServiceConfig};
//! let listener = tokio::net::TcpListener::bind("127.0.0.1:50051").await?;
//! let service = Service::new(&ServiceConfig::default())?;
//! let health = tonic_health::server::HealthReporter::new();
//! let (tx, rx) = tokio::sync::oneshot::channel::<()>();
//! let server = tokio::spawn(pulso::grpc::serve_with_health(listener, service.clone(), None, Default::default(), health.clone(), async move {
//!     let _ = rx.await;
//! }));
//! // ... draining: NOT_SERVING at once, then stop
//! pulso::grpc::set_health(&health, false).await;
//! let _ = tx.send(());
//! server.await??;
//! # Ok(()) }
//! ```
//!
//! Telemetry of every AnalysisService call (see [`analysis`]): the request id of metadata
//! `x-request-id` (reused if sent, else a new UUIDv4) echoed in the response metadata; a
//! `grpc` span with `method`, `op`, `request_id`, `outcome`, `latency_ms`; the counter
//! `grpc_requests_total{method,code}` and the histogram
//! `grpc_request_duration_seconds{method}`, where `method` is the full gRPC path
//! (`/pulso.v1.AnalysisService/C2d`) and `code` the canonical status name (`OK`,
//! `INVALID_ARGUMENT`, ...).

pub mod analysis;
pub mod call;
pub mod convert;
pub mod jobs;
pub mod status;

use std::future::Future;
use std::time::Duration;

use tonic::service::interceptor::InterceptedService;
use tonic::transport::server::TcpIncoming;
use tonic_health::ServingStatus;
use tonic_health::server::{HealthReporter, HealthService};

use crate::service::Service;

/// The code generated from `proto/pulso/v1/*.proto` (messages, server and client).
#[allow(missing_docs, clippy::all, clippy::pedantic)]
pub mod pb {
    tonic::include_proto!("pulso.v1");
}

/// The encoded `FileDescriptorSet` of `proto/` (with its imports), for reflection.
pub const FILE_DESCRIPTOR_SET: &[u8] =
    include_bytes!(concat!(env!("OUT_DIR"), "/pulso_descriptor.bin"));

/// Largest request message accepted (bytes). A batch of `max_batch` items or a
/// `frequency` request with `max_frequencies` given frequencies fits well below it; tonic's
/// default of 4 MiB would reject the largest valid requests.
pub const MAX_DECODING_MESSAGE_SIZE: usize = 16 * 1024 * 1024;

/// Largest response message sent (bytes): a `step` or `frequency` answer at `max_points`
/// is a few MiB; a synchronous batch of many large answers beyond this fails with
/// RESOURCE_EXHAUSTED, and should go through `BatchStream` (one message per item).
pub const MAX_ENCODING_MESSAGE_SIZE: usize = 64 * 1024 * 1024;

/// HTTP/2 streams (calls) in flight per connection, as many as the service's default
/// concurrency limit (`ServiceConfig::max_concurrency`).
pub const MAX_CONCURRENT_STREAMS: u32 = 256;

/// Interval of HTTP/2 keep-alive pings to idle clients.
pub const HTTP2_KEEPALIVE_INTERVAL: Duration = Duration::from_secs(30);

/// How often [`serve`] polls [`Service::is_ready`] to update the health status.
pub const HEALTH_POLL_INTERVAL: Duration = Duration::from_millis(200);

/// The fully-qualified name of the analysis service (`pulso.v1.AnalysisService`).
pub const ANALYSIS_SERVICE_NAME: &str = pb::analysis_service_server::SERVICE_NAME;

/// Sets the health of the server (`""`) and of `pulso.v1.AnalysisService` to SERVING
/// (`true`) or NOT_SERVING (`false`); watchers are told at once.
pub async fn set_health(reporter: &HealthReporter, serving: bool) {
    let status = if serving {
        ServingStatus::Serving
    } else {
        ServingStatus::NotServing
    };
    reporter.set_service_status("", status).await;
    reporter
        .set_service_status(ANALYSIS_SERVICE_NAME, status)
        .await;
}

/// Serves AnalysisService, health and reflection on `listener` until `shutdown`
/// completes, then (health NOT_SERVING) drains in-flight calls and returns. Health is SERVING while
/// `service.is_ready()` and follows it within [`HEALTH_POLL_INTERVAL`] (so
/// `service.set_ready(false)` turns it NOT_SERVING).
pub async fn serve(
    listener: tokio::net::TcpListener,
    service: Service,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> Result<(), tonic::transport::Error> {
    serve_with_health(
        listener,
        service,
        None,
        Default::default(),
        HealthReporter::new(),
        shutdown,
    )
    .await
}

/// As [`serve`], with a [`HealthReporter`] the caller keeps: [`set_health`] on it
/// changes the answer of `grpc.health.v1.Health` immediately. The reporter also
/// follows `service.is_ready()` (on each change of readiness).
pub async fn serve_with_health(
    listener: tokio::net::TcpListener,
    service: Service,
    jobs: Option<crate::jobs::Jobs>,
    access: std::sync::Arc<crate::access::Access>,
    reporter: HealthReporter,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> Result<(), tonic::transport::Error> {
    let ready = service.is_ready();
    set_health(&reporter, ready).await;
    let watcher = tokio::spawn(follow_readiness(service.clone(), reporter.clone(), ready));

    let health = tonic_health::pb::health_server::HealthServer::new(
        HealthService::from_health_reporter(reporter.clone()),
    );
    let analysis = InterceptedService::new(
        pb::analysis_service_server::AnalysisServiceServer::new(analysis::Analysis::new(
            service,
            access.clone(),
        ))
        .max_decoding_message_size(MAX_DECODING_MESSAGE_SIZE)
        .max_encoding_message_size(MAX_ENCODING_MESSAGE_SIZE),
        guard(access.clone()),
    );
    let incoming = TcpIncoming::from(listener).with_nodelay(Some(true));
    // once shutdown begins, health answers NOT_SERVING while in-flight calls drain
    let draining = reporter;
    let shutdown = async move {
        shutdown.await;
        set_health(&draining, false).await;
    };
    let result = tonic::transport::Server::builder()
        .max_concurrent_streams(MAX_CONCURRENT_STREAMS)
        .http2_keepalive_interval(Some(HTTP2_KEEPALIVE_INTERVAL))
        .add_service(analysis)
        .add_optional_service(jobs.map(|j| {
            InterceptedService::new(
                pb::jobs_service_server::JobsServiceServer::new(jobs::JobsDoor::new(
                    j,
                    access.clone(),
                ))
                .max_decoding_message_size(MAX_DECODING_MESSAGE_SIZE)
                .max_encoding_message_size(MAX_ENCODING_MESSAGE_SIZE),
                guard(access.clone()),
            )
        }))
        .add_service(health)
        .add_optional_service(reflection_v1())
        .add_optional_service(reflection_v1alpha())
        .serve_with_incoming_shutdown(incoming, shutdown)
        .await;
    watcher.abort();
    result
}

/// The access interceptor of the analysis and job services (health and reflection stay
/// open, like `/healthz` and `/openapi.json`): the `authorization` metadata
/// (`Bearer <key>`) when keys are on, the per-caller request rate limit; the caller goes
/// into the request extensions. Refusals are UNAUTHENTICATED / RESOURCE_EXHAUSTED.
fn guard(
    access: std::sync::Arc<crate::access::Access>,
) -> impl FnMut(tonic::Request<()>) -> Result<tonic::Request<()>, tonic::Status> + Clone {
    move |mut req: tonic::Request<()>| {
        let authz = req
            .metadata()
            .get("authorization")
            .and_then(|v| v.to_str().ok());
        let peer = req.remote_addr().map(|a| a.ip());
        let caller = access.authenticate(authz, peer).map_err(|e| {
            metrics::counter!("pulso_unauthenticated_total", "door" => "grpc").increment(1);
            status::to_status(&e)
        })?;
        access
            .admit_request(&caller)
            .map_err(|e| status::to_status(&e))?;
        if access.keys_required() {
            metrics::counter!("pulso_requests_by_key_total", "door" => "grpc", "key" => caller.label.clone())
                .increment(1);
        }
        req.extensions_mut().insert(caller);
        Ok(req)
    }
}

/// Updates the health status on every change of `service.is_ready()` (the service flag
/// has no notification, so it is polled every [`HEALTH_POLL_INTERVAL`]).
async fn follow_readiness(service: Service, reporter: HealthReporter, mut last: bool) {
    let mut tick = tokio::time::interval(HEALTH_POLL_INTERVAL);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tick.tick().await;
        let now = service.is_ready();
        if now != last {
            tracing::info!(ready = now, "gRPC health follows readiness");
            set_health(&reporter, now).await;
            last = now;
        }
    }
}

/// The reflection builder of both versions: pulso's descriptors and the health service's.
fn reflection_builder() -> tonic_reflection::server::Builder<'static> {
    tonic_reflection::server::Builder::configure()
        .register_encoded_file_descriptor_set(FILE_DESCRIPTOR_SET)
        .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
}

/// `grpc.reflection.v1`, or None (logged) if the compiled-in descriptors are unreadable
/// (a build bug the unit test below catches; the rest of the server still runs).
fn reflection_v1() -> Option<
    tonic_reflection::server::v1::ServerReflectionServer<
        impl tonic_reflection::server::v1::ServerReflection,
    >,
> {
    reflection_builder()
        .build_v1()
        .map_err(|e| tracing::error!(error = %e, "gRPC reflection v1 is off"))
        .ok()
}

/// `grpc.reflection.v1alpha`, or None (logged), as [`reflection_v1`].
fn reflection_v1alpha() -> Option<
    tonic_reflection::server::v1alpha::ServerReflectionServer<
        impl tonic_reflection::server::v1alpha::ServerReflection,
    >,
> {
    reflection_builder()
        .build_v1alpha()
        .map_err(|e| tracing::error!(error = %e, "gRPC reflection v1alpha is off"))
        .ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn descriptors_build_reflection() {
        assert!(reflection_builder().build_v1().is_ok());
        assert!(reflection_builder().build_v1alpha().is_ok());
    }

    #[test]
    fn service_name_is_the_proto_name() {
        assert_eq!(ANALYSIS_SERVICE_NAME, "pulso.v1.AnalysisService");
    }
}
