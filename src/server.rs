//! Binds both listeners, runs the HTTP and gRPC doors on one shared [`Service`], and shuts
//! down gracefully: on SIGTERM/SIGINT (or [`Running::shutdown`]) readiness flips, the
//! listeners stop accepting, in-flight requests finish within the drain time, then the
//! process exits 0.

use std::net::SocketAddr;
use std::time::Duration;

use hyper_util::rt::{TokioExecutor, TokioIo, TokioTimer};
use hyper_util::server::conn::auto::Builder;
use hyper_util::server::graceful::GracefulShutdown;
use hyper_util::service::TowerToHyperService;
use tokio::net::TcpListener;
use tokio::task::JoinHandle;
use tokio_util::sync::CancellationToken;

use crate::config::ServeArgs;
use crate::http::{AppState, router};
use crate::service::Service;
use crate::telemetry;

/// A running server.
pub struct Running {
    /// The bound HTTP address.
    pub http_addr: SocketAddr,
    /// The bound gRPC address.
    pub grpc_addr: SocketAddr,
    /// The shared service.
    pub service: Service,
    shutdown: CancellationToken,
    tasks: Vec<JoinHandle<()>>,
}

impl Running {
    /// A token that stops the server when cancelled.
    pub fn shutdown_token(&self) -> CancellationToken {
        self.shutdown.clone()
    }

    /// Starts the graceful shutdown and waits for both doors to finish.
    pub async fn shutdown(self) {
        self.service.set_ready(false);
        self.shutdown.cancel();
        self.wait().await;
    }

    /// Waits until both doors have stopped.
    pub async fn wait(self) {
        for t in self.tasks {
            let _ = t.await;
        }
    }
}

/// Binds the listeners and starts both doors.
pub async fn start(args: &ServeArgs) -> std::io::Result<Running> {
    let metrics = telemetry::metrics_handle();
    let service = Service::new(&args.service_config())?;
    let http_listener = TcpListener::bind(args.http_addr).await?;
    let grpc_listener = TcpListener::bind(args.grpc_addr).await?;
    let http_addr = http_listener.local_addr()?;
    let grpc_addr = grpc_listener.local_addr()?;
    let shutdown = CancellationToken::new();
    let drain = Duration::from_secs(args.drain_seconds);
    let jobs_cfg = args
        .jobs
        .config()
        .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidInput, e))?;
    let jobs = crate::jobs::Jobs::open(jobs_cfg)
        .await
        .map_err(|e| std::io::Error::other(e.to_string()))?;
    let access = std::sync::Arc::new(
        args.access
            .access()
            .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidInput, e))?,
    );
    if access.keys_required() {
        tracing::info!("API keys required on /v1 and gRPC");
    }
    let state = AppState::new(crate::http::AppParts {
        service: service.clone(),
        http: std::sync::Arc::new(args.http_settings()),
        metrics: metrics.clone(),
        jobs: Some(jobs.clone()),
        access: access.clone(),
    });
    let app = router(state);
    let header_timeout = Duration::from_secs(args.header_timeout_seconds.max(1));
    let record_peer = access.reads_peer();
    let mut tasks = Vec::new();
    tasks.push(tokio::spawn(serve_http(
        http_listener,
        app,
        record_peer,
        header_timeout,
        shutdown.clone(),
        drain,
    )));
    {
        let service = service.clone();
        let token = shutdown.clone();
        let jobs_door = jobs.clone();
        let grpc_access = access.clone();
        tasks.push(tokio::spawn(async move {
            let stop = token.clone();
            let serving = crate::grpc::serve_with_health(
                grpc_listener,
                service,
                Some(jobs_door),
                grpc_access,
                tonic_health::server::HealthReporter::new(),
                async move { stop.cancelled().await },
            );
            let drained = async {
                token.cancelled().await;
                tokio::time::sleep(drain).await;
            };
            tokio::select! {
                r = serving => {
                    if let Err(e) = r {
                        tracing::error!(error = %e, "the gRPC server failed");
                    }
                }
                _ = drained => tracing::warn!("gRPC drain time over; closing the remaining calls"),
            }
        }));
    }
    // job workers and janitor: a running chunk finishes (and is stored) before they stop
    tasks.extend(jobs.spawn(service.clone(), shutdown.clone()));
    // the Prometheus recorder's housekeeping
    {
        let token = shutdown.clone();
        tokio::spawn(async move {
            loop {
                tokio::select! {
                    _ = tokio::time::sleep(Duration::from_secs(5)) => metrics.run_upkeep(),
                    _ = token.cancelled() => break,
                }
            }
        });
    }
    tracing::info!(%http_addr, %grpc_addr, "pulso is serving");
    Ok(Running {
        http_addr,
        grpc_addr,
        service,
        shutdown,
        tasks,
    })
}

/// Runs until SIGTERM or SIGINT, then drains and returns.
pub async fn run(args: &ServeArgs) -> std::io::Result<()> {
    // Listen for the signals before anything else: as PID 1 in a container a signal without
    // a handler is ignored, so a SIGTERM that came while the job store opened would be lost
    // (and the container killed after its stop timeout). One that comes before serving
    // stops the start (nothing is in flight yet) and exits cleanly.
    let mut stop = Box::pin(stop_signal());
    let running = tokio::select! {
        r = start(args) => r?,
        _ = &mut stop => {
            tracing::info!("stopped before serving");
            return Ok(());
        }
    };
    let token = running.shutdown_token();
    let service = running.service.clone();
    tokio::spawn(async move {
        stop.await;
        tracing::info!("shutting down: readiness off, draining in-flight requests");
        service.set_ready(false);
        token.cancel();
    });
    running.wait().await;
    tracing::info!("stopped");
    Ok(())
}

/// Registers the SIGTERM and SIGINT handlers now; the future ends at the first of them.
fn stop_signal() -> impl std::future::Future<Output = ()> + Send + 'static {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{SignalKind, signal};
        let handlers = (
            signal(SignalKind::terminate()),
            signal(SignalKind::interrupt()),
        );
        async move {
            match handlers {
                (Ok(mut term), Ok(mut int)) => {
                    tokio::select! {
                        _ = term.recv() => {}
                        _ = int.recv() => {}
                    }
                }
                _ => {
                    let _ = tokio::signal::ctrl_c().await;
                }
            }
        }
    }
    #[cfg(not(unix))]
    {
        async {
            let _ = tokio::signal::ctrl_c().await;
        }
    }
}

/// The HTTP accept loop (HTTP/1.1 and h2c) with a header-read timeout and graceful drain;
/// each request carries its client's address ([`crate::http::guard::PeerAddr`]) when
/// `record_peer` (the access check reads it: [`crate::access::Access::reads_peer`]).
async fn serve_http(
    listener: TcpListener,
    app: axum::Router,
    record_peer: bool,
    header_timeout: Duration,
    shutdown: CancellationToken,
    drain: Duration,
) {
    let mut builder = Builder::new(TokioExecutor::new());
    builder
        .http1()
        .timer(TokioTimer::new())
        .header_read_timeout(header_timeout)
        .keep_alive(true);
    builder
        .http2()
        .timer(TokioTimer::new())
        .max_concurrent_streams(256);
    let graceful = GracefulShutdown::new();
    loop {
        tokio::select! {
            accepted = listener.accept() => match accepted {
                Ok((stream, peer)) => {
                    let _ = stream.set_nodelay(true);
                    let svc = TowerToHyperService::new(tower::ServiceExt::map_request(
                        app.clone(),
                        move |mut r: axum::http::Request<hyper::body::Incoming>| {
                            // (only for the access check that reads it: an extension is
                            // an allocation and a map insert per request)
                            if record_peer {
                                r.extensions_mut().insert(crate::http::guard::PeerAddr(peer));
                            }
                            r
                        },
                    ));
                    let conn = builder.serve_connection_with_upgrades(TokioIo::new(stream), svc).into_owned();
                    let conn = graceful.watch(conn);
                    tokio::spawn(async move {
                        let _ = conn.await;
                    });
                }
                Err(e) => {
                    // e.g. out of file descriptors: back off instead of spinning
                    tracing::warn!(error = %e, "accept failed");
                    tokio::time::sleep(Duration::from_millis(20)).await;
                }
            },
            _ = shutdown.cancelled() => break,
        }
    }
    drop(listener);
    tokio::select! {
        _ = graceful.shutdown() => {}
        _ = tokio::time::sleep(drain) => tracing::warn!("drain time over; closing the remaining connections"),
    }
}
