//! The second HTTP baseline of `bench/load.sh` (issue 17): the bare axum 0.8 route of
//! `bare_http.rs`, but its handler does the work of pulso's route, by pulso's own code —
//! decode the body into the operation's request (`Request::from_slice`), compute it
//! (`api::execute`, default limits) and encode the answer (`json_out::write_json`) — and
//! nothing else: no request id, span, metrics, access check, concurrency limit, timeout or
//! problem documents. Errors answer a bare 400. It allocates through pulso's allocator
//! ([`pulso::alloc::Allocator`]), as the `pulso` binary does: allocation is part of the work.
//!
//! Measured beside `bare_http` and pulso in the same round it splits pulso's gap to the bare
//! route in two: `work / bare` is what the work itself (decoding, the mathematics, the
//! answer's JSON) leaves of the bare route's requests/s, which no service stack around it can
//! exceed; `pulso / work` is what pulso's own stack costs on top.
//!
//! ```text
//! cargo run --release --example bare_http_work -- 127.0.0.1:18492
//! ```
//!
//! Prints `listening on ADDR` once bound and serves `POST /v1/{op}` until killed.

use axum::Router;
use axum::body::Bytes;
use axum::extract::Path;
use axum::http::{StatusCode, header};
use axum::response::IntoResponse;
use axum::routing::post;
use pulso::api::{Limits, Op, Request, execute, json_out};
use pulso::error::{ApiError, ErrorKind};

#[global_allocator]
static GLOBAL: pulso::alloc::Allocator = pulso::alloc::Allocator;

async fn handler(Path(op): Path<String>, body: Bytes) -> axum::response::Response {
    let Some(op) = Op::from_name(&op) else {
        return (StatusCode::NOT_FOUND, "no such operation").into_response();
    };
    let answer = Request::from_slice(op, &body).and_then(|req| {
        let resp = execute(&req, &Limits::default())?;
        let mut out = Vec::with_capacity(resp.json_size_hint());
        json_out::write_json(&mut out, &resp)
            .map_err(|e| ApiError::new(ErrorKind::Internal, e.to_string()))?;
        Ok(out)
    });
    match answer {
        Ok(out) => ([(header::CONTENT_TYPE, "application/json")], out).into_response(),
        Err(e) => (StatusCode::BAD_REQUEST, e.to_string()).into_response(),
    }
}

#[tokio::main]
async fn main() -> Result<(), Box<dyn std::error::Error>> {
    let addr = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "127.0.0.1:18492".into());
    let listener = tokio::net::TcpListener::bind(&addr).await?;
    println!("listening on {}", listener.local_addr()?);
    let app = Router::new().route("/v1/{op}", post(handler));
    axum::serve(listener, app).await?;
    Ok(())
}
