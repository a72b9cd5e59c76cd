//! The HTTP baseline of `bench/load.sh` (issue 17): a bare axum 0.8 route — one POST
//! handler that parses the body into a `serde_json::Value` and answers a fixed JSON text of
//! about 150 bytes — on the default tokio runtime, with no middleware. Its requests/s are
//! what the HTTP stack alone allows on this machine; pulso's routes are reported as ratios
//! of it, measured in the same run.
//!
//! ```text
//! cargo run --release --example bare_http -- 127.0.0.1:18490
//! ```
//!
//! Prints `listening on ADDR` once bound and serves `POST /` (any path) until killed.

use axum::Router;
use axum::body::Bytes;
use axum::http::{StatusCode, header};
use axum::response::IntoResponse;
use axum::routing::post;

/// The fixed answer (about the size of a small pulso response).
const ANSWER: &str = r#"{"system":{"num":[0.07462343352233503,-0.09161657903736814],"den":[1.0,-1.570886765531387,0.7408182206817179],"ts":0.1},"method":"zoh","ok":true}"#;

async fn handler(body: Bytes) -> axum::response::Response {
    match serde_json::from_slice::<serde_json::Value>(&body) {
        Ok(v) => {
            std::hint::black_box(v);
            ([(header::CONTENT_TYPE, "application/json")], ANSWER).into_response()
        }
        Err(_) => (StatusCode::BAD_REQUEST, "not JSON").into_response(),
    }
}

#[tokio::main]
async fn main() -> Result<(), Box<dyn std::error::Error>> {
    let addr = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "127.0.0.1:18490".into());
    let listener = tokio::net::TcpListener::bind(&addr).await?;
    println!("listening on {}", listener.local_addr()?);
    let app = Router::new()
        .route("/", post(handler))
        .fallback(post(handler));
    axum::serve(listener, app).await?;
    Ok(())
}
