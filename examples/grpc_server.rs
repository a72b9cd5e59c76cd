//! A stand-alone gRPC server for trying the door (e.g. with `examples/python/grpc_client.py`
//! or `scripts/grpc_crosscheck.py`) before `pulso serve` has its gRPC listener:
//!
//! ```text
//! cargo run --example grpc_server -- 127.0.0.1:50051
//! ```
//!
//! Prints `listening on ADDR` once bound (port 0 picks a free one) and serves
//! `pulso.v1.AnalysisService`, health and reflection until Ctrl-C (or SIGTERM).

use pulso::service::{Service, ServiceConfig};

#[tokio::main]
async fn main() -> Result<(), Box<dyn std::error::Error>> {
    let addr = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "127.0.0.1:50051".into());
    let listener = tokio::net::TcpListener::bind(&addr).await?;
    println!("listening on {}", listener.local_addr()?);
    let service = Service::new(&ServiceConfig::default())?;
    let shutdown = async {
        #[cfg(unix)]
        {
            use tokio::signal::unix::{SignalKind, signal};
            match signal(SignalKind::terminate()) {
                Ok(mut term) => {
                    tokio::select! {
                        _ = tokio::signal::ctrl_c() => {}
                        _ = term.recv() => {}
                    }
                }
                Err(_) => {
                    let _ = tokio::signal::ctrl_c().await;
                }
            }
        }
        #[cfg(not(unix))]
        {
            let _ = tokio::signal::ctrl_c().await;
        }
    };
    pulso::grpc::serve(listener, service, shutdown).await?;
    Ok(())
}
