//! The service both doors share: runs `api::execute` off the async runtime, on a bounded
//! compute pool (rayon, one thread per core: a per-request `spawn_blocking` costs more in
//! thread wake-ups than a c2d costs to compute), under a concurrency limit and a compute
//! timeout; records per-operation metrics; holds the readiness flag.
//!
//! Requests that are certainly small ([`Request::is_light`]: an a-priori work bound of a
//! few tens of microseconds, e.g. a c2d of order <= 10) are computed inline instead:
//! measured in-process, a c2d through the pool costs 34 µs of CPU per request against 8 µs
//! inline, the difference being two thread wake-ups. Everything else, and every batch, goes
//! to the pool under the compute timeout.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use serde_json::Value;
use tokio::sync::{OwnedSemaphorePermit, Semaphore, oneshot};

use crate::api::batch::{BatchResult, run_item};
use crate::api::{Limits, Operation, Request, Response, execute, execute_op};
use crate::error::{ApiError, ErrorKind};

/// Settings of the shared service.
#[derive(Clone, Debug)]
pub struct ServiceConfig {
    /// Request limits.
    pub limits: Limits,
    /// Most computations in flight; beyond, requests get 503 / UNAVAILABLE with Retry-After.
    pub max_concurrency: usize,
    /// Time budget of one computation.
    pub compute_timeout: Duration,
    /// Time budget of one synchronous batch.
    pub batch_timeout: Duration,
    /// Threads of the compute pool (0 = one per core).
    pub compute_threads: usize,
}

impl Default for ServiceConfig {
    fn default() -> Self {
        ServiceConfig {
            limits: Limits::default(),
            max_concurrency: 256,
            compute_timeout: Duration::from_secs(10),
            batch_timeout: Duration::from_secs(120),
            compute_threads: 0,
        }
    }
}

struct Inner {
    limits: Arc<Limits>,
    permits: Arc<Semaphore>,
    pool: rayon::ThreadPool,
    compute_timeout: Duration,
    batch_timeout: Duration,
    ready: AtomicBool,
}

/// Cheap to clone; every clone shares the same limits, pool, permits and readiness.
#[derive(Clone)]
pub struct Service {
    inner: Arc<Inner>,
}

/// How a computation ended, for metrics and spans.
pub fn outcome<T>(r: &Result<T, ApiError>) -> &'static str {
    match r {
        Ok(_) => "ok",
        Err(e) => e.kind.code(),
    }
}

fn bug(what: &str) -> ApiError {
    ApiError::new(
        ErrorKind::Internal,
        format!("the {what} failed unexpectedly (a bug); it has been logged"),
    )
}

impl Service {
    /// A new service (ready); an error when the compute pool's threads cannot start.
    pub fn new(cfg: &ServiceConfig) -> std::io::Result<Self> {
        let threads = if cfg.compute_threads == 0 {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(2)
        } else {
            cfg.compute_threads
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("pulso-compute-{i}"))
            // jobs catch their own panics; this only keeps a stray one from aborting
            .panic_handler(|_| tracing::error!("a compute job panicked"))
            .build()
            .map_err(|e| std::io::Error::other(format!("the compute pool could not start: {e}")))?;
        Ok(Service {
            inner: Arc::new(Inner {
                limits: Arc::new(cfg.limits.clone()),
                permits: Arc::new(Semaphore::new(cfg.max_concurrency.max(1))),
                pool,
                compute_timeout: cfg.compute_timeout,
                batch_timeout: cfg.batch_timeout,
                ready: AtomicBool::new(true),
            }),
        })
    }

    /// The request limits.
    pub fn limits(&self) -> &Limits {
        &self.inner.limits
    }

    /// Ready to take traffic (false while draining).
    pub fn is_ready(&self) -> bool {
        self.inner.ready.load(Ordering::SeqCst)
    }

    /// Flips readiness (off when draining).
    pub fn set_ready(&self, ready: bool) {
        self.inner.ready.store(ready, Ordering::SeqCst);
    }

    fn permit(&self) -> Result<OwnedSemaphorePermit, ApiError> {
        self.inner.permits.clone().try_acquire_owned().map_err(|_| {
            metrics::counter!("pulso_rejected_total", "reason" => "concurrency").increment(1);
            ApiError::new(
                ErrorKind::Unavailable,
                "the service is at its concurrency limit; retry shortly",
            )
            .retry_after(1)
        })
    }

    /// Runs `job` on the compute pool, holding `permit` until it ends, and waits at most
    /// `timeout` for it (a computation that overruns keeps its permit until done: the
    /// capacity really is in use). `None` when the job panicked; the panic is logged in the
    /// caller's span (which carries the request id).
    async fn on_pool<T: Send + 'static>(
        &self,
        permit: OwnedSemaphorePermit,
        timeout: Duration,
        job: impl FnOnce() -> T + Send + 'static,
    ) -> Result<Option<T>, tokio::time::error::Elapsed> {
        let (tx, rx) = oneshot::channel();
        let span = tracing::Span::current();
        let dispatch = tracing::dispatcher::get_default(|d| d.clone());
        self.inner.pool.spawn(move || {
            let _permit = permit;
            let r = tracing::dispatcher::with_default(&dispatch, || {
                span.in_scope(|| catch_logged(job))
            });
            let _ = tx.send(r);
        });
        tokio::time::timeout(timeout, async move { rx.await.ok().flatten() }).await
    }

    /// Runs `job` within the concurrency limit: inline when `light` (a-priori bounded to
    /// tens of microseconds: cheaper here than on another thread), else on the pool under
    /// the compute timeout; records the metrics of `label`.
    async fn run_job<T: Send + 'static>(
        &self,
        label: &'static str,
        light: bool,
        job: impl FnOnce(&Limits) -> Result<T, ApiError> + Send + 'static,
    ) -> Result<T, ApiError> {
        if light {
            return self.inline(label, job);
        }
        let timeout = self.inner.compute_timeout;
        self.timed_on_pool(label, timeout, job, || {
            format!(
                "the computation exceeded the compute timeout of {} ms",
                timeout.as_millis()
            )
        })
        .await
    }

    /// Runs `job` on the pool within the concurrency limit and `timeout` (beyond it a
    /// deadline_exceeded error saying `exceeded()`), recording the metrics of `label`: the
    /// one body of [`Service::run_job`]'s pool path and [`Service::compute_batch`].
    async fn timed_on_pool<T: Send + 'static>(
        &self,
        label: &'static str,
        timeout: std::time::Duration,
        job: impl FnOnce(&Limits) -> Result<T, ApiError> + Send + 'static,
        exceeded: impl FnOnce() -> String,
    ) -> Result<T, ApiError> {
        let permit = self.permit()?;
        let limits = self.inner.limits.clone();
        let start = Instant::now();
        let r = match self.on_pool(permit, timeout, move || job(&limits)).await {
            Ok(Some(r)) => r,
            Ok(None) => Err(bug(label)),
            Err(_) => Err(ApiError::new(ErrorKind::DeadlineExceeded, exceeded())),
        };
        record(label, &r, start);
        r
    }

    /// Runs `job` here (the light path of [`Service::run_job`]): within the concurrency
    /// limit, a panic answered as an internal error, the metrics of `label` recorded.
    fn inline<T>(
        &self,
        label: &'static str,
        job: impl FnOnce(&Limits) -> Result<T, ApiError>,
    ) -> Result<T, ApiError> {
        let permit = self.permit()?;
        let start = Instant::now();
        let r = catch_logged(|| job(&self.inner.limits)).unwrap_or_else(|| Err(bug(label)));
        drop(permit);
        record(label, &r, start);
        r
    }

    /// A request that is certainly light ([`Request::is_light`]) computed here and now,
    /// exactly as [`Service::run`] would compute it (same limit, metrics and panic
    /// handling); `None` for any other request (then call [`Service::run`]). A caller on
    /// the async runtime saves the future of [`Service::run`], which moves the request
    /// and its answer through several states.
    pub fn run_light(&self, req: &Request) -> Option<Result<Response, ApiError>> {
        req.is_light()
            .then(|| self.inline(req.op().name(), |limits| execute(req, limits)))
    }

    /// Runs one request of any operation off the runtime, within the concurrency limit and
    /// compute timeout.
    pub async fn run(&self, req: Request) -> Result<Response, ApiError> {
        let light = req.is_light();
        self.run_job(req.op().name(), light, move |limits| execute(&req, limits))
            .await
    }

    /// [`Service::run`] for a request of a known operation, answering its own type.
    pub async fn run_op<O: Operation>(&self, req: O::Request) -> Result<O::Response, ApiError> {
        let light = O::is_light(&req);
        self.run_job(O::NAME, light, move |limits| execute_op::<O>(&req, limits))
            .await
    }

    /// [`Service::run_light`] for a request of a known operation ([`Operation::is_light`]).
    pub fn run_op_light<O: Operation>(
        &self,
        req: &O::Request,
    ) -> Option<Result<O::Response, ApiError>> {
        O::is_light(req).then(|| self.inline(O::NAME, |limits| execute_op::<O>(req, limits)))
    }

    /// Runs any CPU job (e.g. rendering a plot) on the compute pool, within the concurrency
    /// limit and the compute timeout; `label` names it in the metrics.
    pub async fn compute<T: Send + 'static>(
        &self,
        label: &'static str,
        job: impl FnOnce() -> Result<T, ApiError> + Send + 'static,
    ) -> Result<T, ApiError> {
        self.run_job(label, false, move |_| job()).await
    }

    /// Runs a long CPU job that fans out on the pool itself (a class of an assignment
    /// graded), within the concurrency limit and the batch time budget; `label` names it
    /// in the metrics.
    pub async fn compute_batch<T: Send + 'static>(
        &self,
        label: &'static str,
        job: impl FnOnce(&Limits) -> Result<T, ApiError> + Send + 'static,
    ) -> Result<T, ApiError> {
        let timeout = self.inner.batch_timeout;
        self.timed_on_pool(label, timeout, job, || {
            format!(
                "the {label} exceeded its time budget of {} s (the batch timeout)",
                timeout.as_secs()
            )
        })
        .await
    }

    /// Renders a plot on the compute pool (within the concurrency limit and the compute
    /// timeout; the metrics name it `plot_step`, `plot_bode`, ...). The plot module takes
    /// the limits and computes through `api`; it does not know the service.
    pub async fn plot(&self, req: crate::plot::PlotRequest) -> Result<String, ApiError> {
        let limits = self.inner.limits.clone();
        self.compute(req.kind.label(), move || crate::plot::render(&req, &limits))
            .await
    }

    /// Runs batch items in parallel across the cores; results in input order, one failing
    /// item does not fail the others.
    pub async fn batch(&self, items: Vec<Value>) -> Result<Vec<BatchResult>, ApiError> {
        let max = self.inner.limits.max_batch;
        if items.len() > max {
            return Err(ApiError::new(
                ErrorKind::PayloadTooLarge,
                format!(
                    "the batch has {} items, above the limit of {max} (configurable: max_batch); use /v1/jobs for more",
                    items.len()
                ),
            )
            .with_field("/requests"));
        }
        let permit = self.permit()?;
        let limits = self.inner.limits.clone();
        let start = Instant::now();
        let n = items.len();
        let job = move || {
            use rayon::prelude::*;
            items
                .into_par_iter()
                .map(|item| run_item(item, &limits))
                .collect::<Vec<_>>()
        };
        let r = match self.on_pool(permit, self.inner.batch_timeout, job).await {
            Ok(Some(v)) => Ok(v),
            Ok(None) => Err(bug("batch")),
            Err(_) => Err(ApiError::new(
                ErrorKind::DeadlineExceeded,
                format!(
                    "the batch exceeded its time budget of {} s; use /v1/jobs",
                    self.inner.batch_timeout.as_secs()
                ),
            )),
        };
        record("batch", &r, start);
        metrics::counter!("pulso_batch_items_total").increment(n as u64);
        r
    }

    /// Runs NDJSON lines (a group of a stream) in parallel on the pool; results in order.
    /// When the group cannot run (saturated, or over the batch time budget) every line
    /// gets that error.
    /// Each line comes with its 1-based input line number, which an error result without
    /// an id names.
    pub async fn lines(&self, lines: Vec<(u64, Vec<u8>)>) -> Vec<BatchResult> {
        let numbers: Vec<u64> = lines.iter().map(|(n, _)| *n).collect();
        let lines = lines.into_iter().map(|(n, l)| (Some(n), l)).collect();
        self.try_numbered_lines(lines).await.unwrap_or_else(|e| {
            numbers
                .iter()
                .map(|&n| BatchResult::failed(Value::Null, &e).at_line(Some(n)))
                .collect()
        })
    }

    /// As [`Service::lines`], with the group-level failure as an error (a job chunk retries
    /// it instead of storing it as the items' results). An item that panics (a bug)
    /// becomes an internal-error result, the others are kept.
    pub async fn try_lines(&self, lines: Vec<Vec<u8>>) -> Result<Vec<BatchResult>, ApiError> {
        self.try_numbered_lines(lines.into_iter().map(|l| (None, l)).collect())
            .await
    }

    /// As [`Service::try_lines`], each line with its input line number when known.
    async fn try_numbered_lines(
        &self,
        lines: Vec<(Option<u64>, Vec<u8>)>,
    ) -> Result<Vec<BatchResult>, ApiError> {
        let n = lines.len();
        let permit = self.permit()?;
        let limits = self.inner.limits.clone();
        let start = Instant::now();
        let job = move || {
            use rayon::prelude::*;
            lines
                .par_iter()
                .map(|(number, l)| {
                    catch_logged(|| crate::api::batch::run_line(l, *number, &limits))
                        .unwrap_or_else(|| BatchResult::failed(Value::Null, &bug("item")))
                })
                .collect::<Vec<_>>()
        };
        let timeout = self.inner.batch_timeout;
        let r = match self.on_pool(permit, timeout, job).await {
            Ok(Some(v)) => Ok(v),
            Ok(None) => Err(bug("group")),
            Err(_) => Err(ApiError::new(
                ErrorKind::DeadlineExceeded,
                "the group of items exceeded the batch time budget",
            )),
        };
        record("batch_lines", &r, start);
        metrics::counter!("pulso_batch_items_total").increment(n as u64);
        r
    }

    /// Runs one batch item (for streams) off the runtime, within the limits.
    pub async fn item(&self, item: Value) -> BatchResult {
        let id = item.get("id").cloned().unwrap_or(Value::Null);
        let permit = match self.permit() {
            Ok(p) => p,
            Err(e) => return BatchResult::failed(id, &e),
        };
        let limits = self.inner.limits.clone();
        match self
            .on_pool(permit, self.inner.compute_timeout, move || {
                run_item(item, &limits)
            })
            .await
        {
            Ok(Some(r)) => r,
            Ok(None) => BatchResult::failed(id, &bug("item")),
            Err(_) => BatchResult::failed(
                id,
                &ApiError::new(
                    ErrorKind::DeadlineExceeded,
                    "the item exceeded the compute timeout",
                ),
            ),
        }
    }
}

/// Runs `f`, turning a panic (a bug) into `None` after logging its message as an error in
/// the current span.
fn catch_logged<T>(f: impl FnOnce() -> T) -> Option<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(v) => Some(v),
        Err(payload) => {
            let message = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "(no message)".to_string());
            tracing::error!(panic = %message, "a computation panicked (a bug)");
            None
        }
    }
}

/// `pulso_operations_total{op, outcome}` and `pulso_operation_duration_seconds{op}`.
static OPERATION_METRICS: crate::telemetry::RouteMetrics = crate::telemetry::RouteMetrics::new(
    "pulso_operations_total",
    "op",
    "outcome",
    "pulso_operation_duration_seconds",
);

fn record<T>(op: &'static str, r: &Result<T, ApiError>, start: Instant) {
    OPERATION_METRICS.record(op, outcome(r), start.elapsed().as_secs_f64());
}

#[cfg(test)]
mod tests {
    use std::sync::Mutex;

    use tracing::Instrument;

    use super::*;

    /// A log sink the test reads back.
    #[derive(Clone, Default)]
    struct Sink(Arc<Mutex<Vec<u8>>>);

    impl std::io::Write for Sink {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(buf);
            Ok(buf.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    async fn panic_is_logged(light: bool) {
        let sink = Sink::default();
        let writer = sink.clone();
        let subscriber = tracing_subscriber::fmt()
            .with_writer(move || writer.clone())
            .with_ansi(false)
            .finish();
        let _guard = tracing::subscriber::set_default(subscriber);
        let svc = Service::new(&ServiceConfig::default()).unwrap();
        let span = tracing::info_span!("http", request_id = "req-42");
        let r = svc
            .run_job("probe", light, |_| -> Result<(), ApiError> {
                panic!("boom in the core")
            })
            .instrument(span)
            .await;
        let e = r.unwrap_err();
        assert_eq!(e.kind, ErrorKind::Internal);
        assert!(e.message.contains("has been logged"), "{}", e.message);
        let log = String::from_utf8(sink.0.lock().unwrap().clone()).unwrap();
        assert!(log.contains("a computation panicked"), "{log}");
        assert!(log.contains("boom in the core"), "{log}");
        assert!(
            log.contains("req-42"),
            "the log names the request id: {log}"
        );
    }

    #[tokio::test]
    async fn a_panic_on_the_pool_is_logged_with_the_request_id() {
        panic_is_logged(false).await;
    }

    #[tokio::test]
    async fn a_panic_computed_inline_is_logged_with_the_request_id() {
        panic_is_logged(true).await;
    }
}
