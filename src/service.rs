//! The service both doors share: runs `api::execute` off the async runtime under a
//! concurrency limit and a compute timeout, records per-operation metrics, and holds the
//! readiness flag. HTTP and gRPC handlers call [`Service::run`] / [`Service::batch`] and
//! only translate.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use serde_json::Value;
use tokio::sync::{OwnedSemaphorePermit, Semaphore};

use crate::api::batch::{BatchResult, run_item};
use crate::api::{Limits, Request, Response, execute};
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
}

impl Default for ServiceConfig {
    fn default() -> Self {
        ServiceConfig {
            limits: Limits::default(),
            max_concurrency: 256,
            compute_timeout: Duration::from_secs(10),
            batch_timeout: Duration::from_secs(120),
        }
    }
}

struct Inner {
    limits: Arc<Limits>,
    permits: Arc<Semaphore>,
    compute_timeout: Duration,
    batch_timeout: Duration,
    ready: AtomicBool,
}

/// Cheap to clone; every clone shares the same limits, permits and readiness.
#[derive(Clone)]
pub struct Service {
    inner: Arc<Inner>,
}

/// How a computation ended, for metrics and spans.
pub fn outcome(r: &Result<impl Sized, ApiError>) -> &'static str {
    match r {
        Ok(_) => "ok",
        Err(e) => e.kind.code(),
    }
}

impl Service {
    /// A new service (ready).
    pub fn new(cfg: &ServiceConfig) -> Self {
        Service {
            inner: Arc::new(Inner {
                limits: Arc::new(cfg.limits.clone()),
                permits: Arc::new(Semaphore::new(cfg.max_concurrency.max(1))),
                compute_timeout: cfg.compute_timeout,
                batch_timeout: cfg.batch_timeout,
                ready: AtomicBool::new(true),
            }),
        }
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

    /// Runs one request off the runtime, within the concurrency limit and compute timeout.
    pub async fn run(&self, req: Request) -> Result<Response, ApiError> {
        let op = req.op().name();
        let permit = self.permit()?;
        let limits = self.inner.limits.clone();
        let start = Instant::now();
        let task = tokio::task::spawn_blocking(move || {
            let _permit = permit;
            execute(&req, &limits)
        });
        let r = match tokio::time::timeout(self.inner.compute_timeout, task).await {
            Ok(Ok(r)) => r,
            Ok(Err(_)) => Err(ApiError::new(
                ErrorKind::Internal,
                "the computation failed unexpectedly (a bug); it has been logged",
            )),
            Err(_) => Err(ApiError::new(
                ErrorKind::DeadlineExceeded,
                format!(
                    "the computation exceeded the compute timeout of {} ms",
                    self.inner.compute_timeout.as_millis()
                ),
            )),
        };
        record(op, &r, start);
        r
    }

    /// Runs batch items in parallel across the cores; results in input order, one failing
    /// item does not fail the others.
    pub async fn batch(&self, items: Vec<Value>) -> Result<Vec<BatchResult>, ApiError> {
        let max = self.inner.limits.max_batch;
        if items.len() > max {
            return Err(ApiError::new(
                ErrorKind::PayloadTooLarge,
                format!("the batch has {} items, above the limit of {max} (configurable: max_batch); use /v1/jobs for more", items.len()),
            )
            .with_field("/requests"));
        }
        let permit = self.permit()?;
        let limits = self.inner.limits.clone();
        let start = Instant::now();
        let n = items.len();
        let task = tokio::task::spawn_blocking(move || {
            let _permit = permit;
            use rayon::prelude::*;
            items
                .into_par_iter()
                .map(|item| run_item(item, &limits))
                .collect::<Vec<_>>()
        });
        let r = match tokio::time::timeout(self.inner.batch_timeout, task).await {
            Ok(Ok(v)) => Ok(v),
            Ok(Err(_)) => Err(ApiError::new(
                ErrorKind::Internal,
                "the batch failed unexpectedly (a bug)",
            )),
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

    /// Runs one batch item (for streams): off the runtime, within the limits.
    pub async fn item(&self, item: Value) -> BatchResult {
        let limits = self.inner.limits.clone();
        let permit = match self.permit() {
            Ok(p) => p,
            Err(e) => {
                let id = item.get("id").cloned().unwrap_or(Value::Null);
                return BatchResult::failed(id, &e);
            }
        };
        let id = item.get("id").cloned().unwrap_or(Value::Null);
        let task = tokio::task::spawn_blocking(move || {
            let _permit = permit;
            run_item(item, &limits)
        });
        match tokio::time::timeout(self.inner.compute_timeout, task).await {
            Ok(Ok(r)) => r,
            Ok(Err(_)) => BatchResult::failed(
                id,
                &ApiError::new(ErrorKind::Internal, "the item failed unexpectedly (a bug)"),
            ),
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

fn record<T>(op: &'static str, r: &Result<T, ApiError>, start: Instant) {
    let o = outcome(r);
    metrics::counter!("pulso_operations_total", "op" => op, "outcome" => o).increment(1);
    metrics::histogram!("pulso_operation_duration_seconds", "op" => op)
        .record(start.elapsed().as_secs_f64());
}
