//! The gRPC baseline of `bench/load.sh` (issue 17): a bare tonic 0.14 unary RPC that does
//! no work. It answers `pulso.v1.AnalysisService/C2d` — the same path and the same
//! messages as pulso (`pulso::grpc::pb`), so the same load client drives both — with a
//! fixed `C2dResponse` (pulso's own answer to the benchmark's c2d request, computed once
//! at start), decoding each request and encoding the answer with tonic's prost codec, on
//! the default tokio runtime, with no layers (TCP_NODELAY on, as pulso's listener has it). pulso's gRPC C2d is reported as a ratio of it.
//!
//! ```text
//! cargo run --release --example bare_grpc -- 127.0.0.1:18491
//! ```
//!
//! Prints `listening on ADDR` once bound; every other path answers UNIMPLEMENTED.

use std::convert::Infallible;
use std::sync::Arc;
use std::task::{Context, Poll};

use pulso::api::{Limits, Op, Request, c2d};
use pulso::grpc::pb;
use tonic::body::Body;
use tonic::codegen::{BoxFuture, Service, StdError, http};
use tonic::server::{Grpc, NamedService, UnaryService};

/// The fixed answer's source: pulso's c2d of the benchmark's system.
fn answer() -> Result<pb::C2dResponse, Box<dyn std::error::Error>> {
    let body = br#"{"system":{"num":[1,-2],"den":[1,3,20]},"ts":0.1,"method":"zoh"}"#;
    let Request::C2d(req) = Request::from_slice(Op::C2d, body)? else {
        return Err("not a c2d request".into());
    };
    Ok(c2d::run(&req, &Limits::default())?.into())
}

/// The no-op unary handler.
struct Fixed(Arc<pb::C2dResponse>);

impl UnaryService<pb::C2dRequest> for Fixed {
    type Response = pb::C2dResponse;
    type Future = BoxFuture<tonic::Response<pb::C2dResponse>, tonic::Status>;
    fn call(&mut self, request: tonic::Request<pb::C2dRequest>) -> Self::Future {
        std::hint::black_box(request);
        let answer = (*self.0).clone();
        Box::pin(async move { Ok(tonic::Response::new(answer)) })
    }
}

/// The service: one path.
#[derive(Clone)]
struct Bare(Arc<pb::C2dResponse>);

impl NamedService for Bare {
    const NAME: &'static str = "pulso.v1.AnalysisService";
}

impl<B> Service<http::Request<B>> for Bare
where
    B: tonic::codegen::Body + Send + 'static,
    B::Error: Into<StdError> + Send + 'static,
{
    type Response = http::Response<Body>;
    type Error = Infallible;
    type Future = BoxFuture<Self::Response, Infallible>;

    fn poll_ready(&mut self, _cx: &mut Context<'_>) -> Poll<Result<(), Infallible>> {
        Poll::Ready(Ok(()))
    }

    fn call(&mut self, req: http::Request<B>) -> Self::Future {
        let answer = self.0.clone();
        if req.uri().path() == "/pulso.v1.AnalysisService/C2d" {
            Box::pin(async move {
                let mut grpc = Grpc::new(tonic_prost::ProstCodec::default());
                Ok(grpc.unary(Fixed(answer), req).await)
            })
        } else {
            Box::pin(
                async move { Ok(tonic::Status::unimplemented("bare_grpc: C2d only").into_http()) },
            )
        }
    }
}

#[tokio::main]
async fn main() -> Result<(), Box<dyn std::error::Error>> {
    let addr = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "127.0.0.1:18491".into());
    let listener = tokio::net::TcpListener::bind(&addr).await?;
    println!("listening on {}", listener.local_addr()?);
    let bare = Bare(Arc::new(answer()?));
    tonic::transport::Server::builder()
        .add_service(bare)
        .serve_with_incoming(
            tonic::transport::server::TcpIncoming::from(listener).with_nodelay(Some(true)),
        )
        .await?;
    Ok(())
}
