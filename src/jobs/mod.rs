//! Durable async jobs: a submission is stored (items cut into chunks) before it is
//! acknowledged; workers in every process claim chunks from the store, run them through
//! [`Service::lines`] and store the results; a janitor deletes expired jobs. The process
//! keeps no job state of its own, so a restart (SQLite) or another replica (PostgreSQL)
//! carries on where the last one stopped.

pub mod postgres;
pub mod sqlite;
pub mod store;
pub mod view;

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use sha2::{Digest, Sha256};
use tokio::sync::Notify;
use tokio::task::JoinHandle;
use tokio_util::sync::CancellationToken;
use tracing::Instrument;

use crate::api::batch::BatchResult;
use crate::error::{ApiError, ErrorKind};
use crate::service::Service;
use store::{
    ClaimedChunk, ItemResult, JobRecord, JobStatus, JobStore, NewChunk, NewJob, StoreError,
    Submitted, now_ms,
};

/// Which engine holds the jobs.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum StoreSpec {
    /// `DIR/pulso-jobs.sqlite3`.
    Sqlite(PathBuf),
    /// A private in-memory SQLite database (lost at exit; tests).
    Memory,
    /// A PostgreSQL URL shared by replicas.
    Postgres(String),
}

impl StoreSpec {
    /// From `--job-store` (`sqlite`, `memory` or a `postgres://` URL) and `--data-dir`.
    pub fn parse(spec: &str, data_dir: &std::path::Path) -> Result<StoreSpec, String> {
        match spec {
            "sqlite" | "" => Ok(StoreSpec::Sqlite(data_dir.to_path_buf())),
            "memory" => Ok(StoreSpec::Memory),
            s if s.starts_with("postgres://") || s.starts_with("postgresql://") => {
                Ok(StoreSpec::Postgres(s.to_string()))
            }
            other => Err(format!(
                "unknown job store '{}': give sqlite, memory or a postgres:// URL",
                postgres::redact(other)
            )),
        }
    }
}

/// Settings of the job system.
#[derive(Clone, Debug)]
pub struct JobsConfig {
    /// The engine.
    pub store: StoreSpec,
    /// How long finished jobs and their results are kept.
    pub retention: Duration,
    /// Items per job.
    pub max_items: usize,
    /// Bytes of one submission body.
    pub max_body_bytes: usize,
    /// Items waiting or running over all jobs before submissions get 429.
    pub max_queued_items: u64,
    /// Jobs waiting or running before submissions get 429.
    pub max_queued_jobs: u64,
    /// Jobs one owner (API key) may have waiting or running.
    pub max_queued_jobs_per_key: u64,
    /// Items one owner (API key) may have waiting or running.
    pub max_queued_items_per_key: u64,
    /// Concurrent chunk workers in this process.
    pub workers: usize,
    /// Items per chunk.
    pub chunk_items: usize,
    /// A claimed chunk's lease (renewed every third of it while it runs).
    pub lease: Duration,
    /// How often expired jobs are deleted.
    pub janitor_interval: Duration,
    /// How often an idle worker looks for work submitted to another replica.
    pub poll_interval: Duration,
}

impl Default for JobsConfig {
    fn default() -> Self {
        JobsConfig {
            store: StoreSpec::Memory,
            retention: Duration::from_secs(24 * 3600),
            max_items: 100_000,
            max_body_bytes: 256 * 1024 * 1024,
            max_queued_items: 1_000_000,
            max_queued_jobs: 1_000,
            max_queued_jobs_per_key: 100,
            max_queued_items_per_key: 250_000,
            workers: 2,
            chunk_items: 256,
            lease: Duration::from_secs(15),
            janitor_interval: Duration::from_secs(60),
            poll_interval: Duration::from_millis(250),
        }
    }
}

/// The job system of one process.
#[derive(Clone)]
pub struct Jobs {
    inner: Arc<Inner>,
}

struct Inner {
    store: Arc<dyn JobStore>,
    cfg: JobsConfig,
    wake: Notify,
    worker_prefix: String,
}

/// Tries of a chunk's computation when the service cannot take it yet (saturated).
const COMPUTE_ATTEMPTS: u32 = 3;
/// Tries of storing a chunk's results.
const STORE_ATTEMPTS: u32 = 5;

/// The item lines of a stored chunk payload (lines joined by `\n`).
fn chunk_lines(payload: &[u8]) -> Vec<Vec<u8>> {
    if payload.is_empty() {
        return Vec::new();
    }
    payload.split(|&b| b == b'\n').map(<[u8]>::to_vec).collect()
}

/// Computes a chunk's lines, retrying [`COMPUTE_ATTEMPTS`] times with doubling pauses when
/// the service cannot take them yet; after the last, every line gets that error.
async fn compute_with_retries(service: &Service, lines: Vec<Vec<u8>>) -> Vec<BatchResult> {
    let n = lines.len();
    let mut attempt = 0;
    loop {
        match service.try_lines(lines.clone()).await {
            Ok(r) => return r,
            Err(e) if attempt + 1 < COMPUTE_ATTEMPTS => {
                tracing::warn!(error = %e.message, "a job chunk could not run yet; retrying");
                tokio::time::sleep(Duration::from_millis(500 << attempt)).await;
                attempt += 1;
            }
            Err(e) => {
                return (0..n)
                    .map(|_| BatchResult::failed(serde_json::Value::Null, &e))
                    .collect();
            }
        }
    }
}

/// The results as stored rows, indexed from `first_idx`.
fn item_results(first_idx: u64, results: &[BatchResult]) -> Vec<ItemResult> {
    results
        .iter()
        .enumerate()
        .map(|(k, r)| ItemResult {
            idx: first_idx + k as u64,
            ok: r.ok,
            body: serde_json::to_string(r).unwrap_or_else(|e| {
                format!(
                    "{{\"id\":null,\"ok\":false,\"error\":{{\"code\":\"internal\",\"message\":\"the result could not be encoded: {e}\"}}}}"
                )
            }),
        })
        .collect()
}

/// How often [`Jobs::follow`] looks for new results of a running job.
pub const FOLLOW_POLL: Duration = Duration::from_millis(100);

fn store_error(e: StoreError) -> ApiError {
    tracing::error!(error = %e, "job store failure");
    ApiError::new(
        ErrorKind::Unavailable,
        "the job store is unavailable; retry shortly",
    )
    .retry_after(5)
}

fn not_found(id: &str) -> ApiError {
    ApiError::new(
        ErrorKind::NotFound,
        format!("no job '{id}' (unknown, deleted, expired after its retention time, or not yours)"),
    )
}

/// What a submission became.
#[derive(Clone, Debug)]
pub struct Accepted {
    /// The job.
    pub job: JobRecord,
    /// False when an idempotency key named an existing job.
    pub created: bool,
}

impl Jobs {
    /// Opens the store (migrating it).
    pub async fn open(cfg: JobsConfig) -> Result<Jobs, StoreError> {
        let store: Arc<dyn JobStore> = match &cfg.store {
            StoreSpec::Sqlite(dir) => {
                let dir = dir.clone();
                Arc::new(
                    tokio::task::spawn_blocking(move || sqlite::SqliteStore::open(&dir))
                        .await
                        .map_err(|e| StoreError(e.to_string()))??,
                )
            }
            StoreSpec::Memory => Arc::new(sqlite::SqliteStore::in_memory()?),
            StoreSpec::Postgres(url) => {
                let store = postgres::PgStore::open(url)?;
                // Down at start-up is not fatal: the synchronous routes serve, the job
                // routes answer 503 with Retry-After until the server is reachable.
                if let Err(e) = store.check().await {
                    tracing::warn!(
                        error = %e,
                        "PostgreSQL unreachable at start-up; job routes answer 503 until it is"
                    );
                }
                Arc::new(store)
            }
        };
        tracing::info!(engine = store.engine(), "job store open");
        Ok(Jobs {
            inner: Arc::new(Inner {
                store,
                cfg,
                wake: Notify::new(),
                worker_prefix: uuid::Uuid::new_v4().simple().to_string(),
            }),
        })
    }

    /// The settings.
    pub fn config(&self) -> &JobsConfig {
        &self.inner.cfg
    }

    /// The store.
    pub fn store(&self) -> &dyn JobStore {
        self.inner.store.as_ref()
    }

    /// Stores a job of `items` (NDJSON lines) for `owner`; `body_sha256` identifies the
    /// submission for the idempotency key. 429 when the queue is full, 409 when the key
    /// names a job with another body.
    pub async fn submit(
        &self,
        owner: &str,
        idempotency_key: Option<String>,
        body_sha256: String,
        items: Vec<Vec<u8>>,
    ) -> Result<Accepted, ApiError> {
        let cfg = &self.inner.cfg;
        if items.len() > cfg.max_items {
            return Err(ApiError::new(
                ErrorKind::PayloadTooLarge,
                format!("a job holds at most {} items", cfg.max_items),
            ));
        }
        if let Some(key) = &idempotency_key
            && let Some(existing) = self.find_by_key(owner, key, &body_sha256).await?
        {
            return Ok(existing);
        }
        let depth = self.store().queue_depth().await.map_err(store_error)?;
        if depth.jobs >= cfg.max_queued_jobs
            || depth.items + items.len() as u64 > cfg.max_queued_items
        {
            metrics::counter!("pulso_jobs_rejected_total", "reason" => "queue_full").increment(1);
            return Err(ApiError::new(
                ErrorKind::ResourceExhausted,
                format!(
                    "the job queue is full ({} jobs, {} items waiting; limits {} jobs, {} items); retry later",
                    depth.jobs, depth.items, cfg.max_queued_jobs, cfg.max_queued_items
                ),
            )
            .retry_after(5));
        }
        if !owner.is_empty() {
            let mine = self.store().owner_depth(owner).await.map_err(store_error)?;
            if mine.jobs >= cfg.max_queued_jobs_per_key
                || mine.items + items.len() as u64 > cfg.max_queued_items_per_key
            {
                metrics::counter!("pulso_jobs_rejected_total", "reason" => "key_queue_full")
                    .increment(1);
                return Err(ApiError::new(
                    ErrorKind::ResourceExhausted,
                    format!(
                        "this key has {} jobs ({} items) waiting; its limits are {} jobs and {} items; retry when some finish",
                        mine.jobs, mine.items, cfg.max_queued_jobs_per_key, cfg.max_queued_items_per_key
                    ),
                )
                .retry_after(5));
            }
        }
        let total = items.len() as u64;
        let mut chunks = Vec::with_capacity(items.len().div_ceil(cfg.chunk_items.max(1)));
        for (k, group) in items.chunks(cfg.chunk_items.max(1)).enumerate() {
            chunks.push(NewChunk {
                first_idx: (k * cfg.chunk_items.max(1)) as u64,
                n_items: group.len() as u32,
                payload: group.join(&b'\n'),
            });
        }
        let record = JobRecord {
            id: uuid::Uuid::new_v4().to_string(),
            owner: owner.to_string(),
            status: JobStatus::Queued,
            total,
            completed: 0,
            failed_items: 0,
            created_ms: now_ms(),
            started_ms: None,
            finished_ms: None,
            expires_ms: None,
            idempotency_key,
            body_sha256,
        };
        let out = self
            .store()
            .submit(NewJob { record, chunks })
            .await
            .map_err(store_error)?;
        let accepted = self.accepted(out)?;
        if accepted.created {
            metrics::counter!("pulso_jobs_submitted_total").increment(1);
            tracing::info!(job_id = %accepted.job.id, total, "job accepted");
            self.inner.wake.notify_waiters();
        }
        Ok(accepted)
    }

    async fn find_by_key(
        &self,
        owner: &str,
        key: &str,
        sha: &str,
    ) -> Result<Option<Accepted>, ApiError> {
        let found = self
            .store()
            .find_by_key(owner, key)
            .await
            .map_err(store_error)?;
        match found {
            None => Ok(None),
            Some(job) if job.body_sha256 == sha => Ok(Some(Accepted {
                job,
                created: false,
            })),
            Some(job) => self.accepted(Submitted::Conflict(job)).map(Some),
        }
    }

    fn accepted(&self, out: Submitted) -> Result<Accepted, ApiError> {
        match out {
            Submitted::Created(job) => Ok(Accepted { job, created: true }),
            Submitted::Existing(job) => Ok(Accepted {
                job,
                created: false,
            }),
            Submitted::Conflict(job) => Err(ApiError::new(
                ErrorKind::AlreadyExists,
                format!(
                    "the idempotency key was used for job {} with a different body; use a new key for a new job",
                    job.id
                ),
            )
            .with_field("/headers/idempotency-key")),
        }
    }

    /// The job, if it exists and belongs to `owner`.
    pub async fn get(&self, owner: &str, id: &str) -> Result<JobRecord, ApiError> {
        match self.store().get(id).await.map_err(store_error)? {
            Some(j) if j.owner == owner => Ok(j),
            _ => Err(not_found(id)),
        }
    }

    /// Results `offset .. offset + limit` of a job of `owner`: the run of consecutive
    /// indices from `offset` while the job runs (no holes), everything stored once it is
    /// over.
    pub async fn results(
        &self,
        owner: &str,
        id: &str,
        offset: u64,
        limit: u64,
    ) -> Result<(JobRecord, Vec<(u64, String)>), ApiError> {
        let job = self.get(owner, id).await?;
        let mut rows = self
            .store()
            .results(id, offset, limit)
            .await
            .map_err(store_error)?;
        if !job.status.is_terminal() {
            let run = rows
                .iter()
                .enumerate()
                .take_while(|(k, (idx, _))| *idx == offset + *k as u64)
                .count();
            rows.truncate(run);
        }
        Ok((job, rows))
    }

    /// The results of a job of `owner` from `offset` on, page by page (at most `page` rows
    /// each, in index order), as they become stored: with `follow`, polling every
    /// [`FOLLOW_POLL`] while the job runs and ending when it is over and everything stored
    /// was read; without, ending at the first empty page. A cancelled job's holes are
    /// skipped. A store error is the last item.
    pub fn follow(
        &self,
        owner: String,
        id: String,
        offset: u64,
        page: u64,
        follow: bool,
    ) -> impl futures_util::Stream<Item = Result<Vec<(u64, String)>, ApiError>> + Send + 'static
    {
        struct State {
            jobs: Jobs,
            owner: String,
            id: String,
            offset: u64,
            over: bool,
        }
        let start = State {
            jobs: self.clone(),
            owner,
            id,
            offset,
            over: false,
        };
        futures_util::stream::unfold(start, move |mut st| async move {
            loop {
                if st.over {
                    return None;
                }
                let (job, rows) = match st.jobs.results(&st.owner, &st.id, st.offset, page).await {
                    Ok(r) => r,
                    Err(e) => {
                        st.over = true;
                        return Some((Err(e), st));
                    }
                };
                let got = rows.len();
                if let Some((last, _)) = rows.last() {
                    st.offset = last + 1;
                }
                if got == 0 && job.status.is_terminal() {
                    // a cancelled job's holes are permanent: skip past them
                    st.offset = st.offset.saturating_add(page);
                }
                st.over = st.offset >= job.total || (!follow && got == 0);
                if got > 0 {
                    return Some((Ok(rows), st));
                }
                if !st.over {
                    tokio::time::sleep(FOLLOW_POLL).await;
                }
            }
        })
    }

    /// Cancels a job of `owner`.
    pub async fn cancel(&self, owner: &str, id: &str) -> Result<JobRecord, ApiError> {
        self.get(owner, id).await?;
        let rec = self
            .store()
            .cancel(id, now_ms(), self.inner.cfg.retention.as_millis() as i64)
            .await
            .map_err(store_error)?
            .ok_or_else(|| not_found(id))?;
        tracing::info!(job_id = %id, status = rec.status.as_str(), "job cancel requested");
        Ok(rec)
    }

    /// Deletes a job of `owner`: cancels it first when it is queued or running (no chunk
    /// not yet claimed runs; one that computes stores nothing), then removes it with its
    /// input and results. Afterwards the job is unknown (404 / NOT_FOUND).
    pub async fn delete(&self, owner: &str, id: &str) -> Result<(), ApiError> {
        let job = self.get(owner, id).await?;
        if !job.status.is_terminal() {
            self.store()
                .cancel(id, now_ms(), self.inner.cfg.retention.as_millis() as i64)
                .await
                .map_err(store_error)?;
        }
        if !self.store().delete(id).await.map_err(store_error)? {
            return Err(not_found(id));
        }
        tracing::info!(job_id = %id, status = job.status.as_str(), "job deleted");
        Ok(())
    }

    /// SHA-256 (hex) of a submission body.
    pub fn digest(body: &[u8]) -> String {
        let d = Sha256::digest(body);
        d.iter().map(|b| format!("{b:02x}")).collect()
    }

    /// Starts the workers, the janitor and the gauges; they stop when `shutdown` fires
    /// (a running chunk is finished first).
    pub fn spawn(&self, service: Service, shutdown: CancellationToken) -> Vec<JoinHandle<()>> {
        let mut tasks = Vec::new();
        for w in 0..self.inner.cfg.workers.max(1) {
            let jobs = self.clone();
            let service = service.clone();
            let stop = shutdown.clone();
            let name = format!("{}-{w}", self.inner.worker_prefix);
            tasks.push(tokio::spawn(async move {
                jobs.worker(name, service, stop).await
            }));
        }
        let jobs = self.clone();
        tasks.push(tokio::spawn(async move { jobs.janitor(shutdown).await }));
        tasks
    }

    async fn worker(&self, name: String, service: Service, stop: CancellationToken) {
        let cfg = &self.inner.cfg;
        while !stop.is_cancelled() {
            let lease = cfg.lease.as_millis() as i64;
            match self.store().claim(&name, now_ms(), lease).await {
                Ok(Some(chunk)) => {
                    let span = tracing::info_span!(
                        "job_chunk",
                        job_id = %chunk.job_id,
                        chunk = chunk.chunk,
                        items = chunk.n_items
                    );
                    self.run_chunk(&name, &service, chunk)
                        .instrument(span)
                        .await;
                }
                Ok(None) => {
                    tokio::select! {
                        _ = self.inner.wake.notified() => {}
                        _ = tokio::time::sleep(cfg.poll_interval) => {}
                        _ = stop.cancelled() => {}
                    }
                }
                Err(e) => {
                    tracing::warn!(error = %e, "claiming a job chunk failed; retrying");
                    tokio::select! {
                        _ = tokio::time::sleep(Duration::from_secs(1)) => {}
                        _ = stop.cancelled() => {}
                    }
                }
            }
        }
    }

    /// Runs one claimed chunk: computes its lines while renewing the lease, stores the
    /// results (retrying), records the metrics.
    async fn run_chunk(&self, worker: &str, service: &Service, chunk: ClaimedChunk) {
        let start = Instant::now();
        let lines = chunk_lines(&chunk.payload);
        let n = lines.len();
        let renewing = CancellationToken::new();
        let renewer = self.keep_lease(&chunk, worker, renewing.clone());
        let results = compute_with_retries(service, lines).await;
        // encoding a chunk of long results takes tens of milliseconds: not on the runtime
        let first_idx = chunk.first_idx;
        let items = match tokio::task::spawn_blocking(move || item_results(first_idx, &results))
            .await
        {
            Ok(items) => items,
            Err(e) => {
                tracing::error!(error = %e, "encoding a chunk's results failed; its lease will expire and it will re-run");
                renewing.cancel();
                let _ = renewer.await;
                return;
            }
        };
        let failed = items.iter().filter(|r| !r.ok).count() as u64;
        let compute = start.elapsed();
        let stored = self.store_results(&chunk, items).await;
        renewing.cancel();
        let _ = renewer.await;
        if stored {
            metrics::counter!("pulso_job_items_total", "outcome" => "ok")
                .increment(n as u64 - failed);
            metrics::counter!("pulso_job_items_total", "outcome" => "error").increment(failed);
            if n > 0 {
                let per_item = compute.as_secs_f64() / n as f64;
                metrics::histogram!("pulso_job_item_duration_seconds").record(per_item);
            }
            metrics::histogram!("pulso_job_chunk_duration_seconds")
                .record(start.elapsed().as_secs_f64());
        } else {
            tracing::error!(
                "a chunk's results could not be stored; its lease will expire and it will re-run"
            );
        }
    }

    /// Renews the chunk's lease every third of the lease until `done` (or the lease is
    /// lost), so it stays ours while it computes.
    fn keep_lease(
        &self,
        chunk: &ClaimedChunk,
        worker: &str,
        done: CancellationToken,
    ) -> JoinHandle<()> {
        let jobs = self.clone();
        let chunk = chunk.clone();
        let worker = worker.to_string();
        let every = self.inner.cfg.lease / 3;
        tokio::spawn(async move {
            loop {
                tokio::select! {
                    _ = tokio::time::sleep(every) => {}
                    _ = done.cancelled() => return,
                }
                let until = now_ms() + jobs.inner.cfg.lease.as_millis() as i64;
                match jobs.store().renew(&chunk, &worker, until).await {
                    Ok(true) => {}
                    Ok(false) => {
                        tracing::warn!("the chunk's lease was lost; another worker may re-run it");
                        return;
                    }
                    Err(e) => tracing::warn!(error = %e, "renewing a lease failed"),
                }
            }
        })
    }

    /// Stores a chunk's results, retrying a failing store [`STORE_ATTEMPTS`] times with
    /// doubling pauses; false when it never succeeded.
    async fn store_results(&self, chunk: &ClaimedChunk, items: Vec<ItemResult>) -> bool {
        let retention = self.inner.cfg.retention.as_millis() as i64;
        for attempt in 0..STORE_ATTEMPTS {
            match self
                .store()
                .complete(chunk, items.clone(), now_ms(), retention)
                .await
            {
                Ok(()) => return true,
                Err(e) => {
                    tracing::warn!(error = %e, attempt, "storing a chunk's results failed");
                    tokio::time::sleep(Duration::from_millis(200 << attempt)).await;
                }
            }
        }
        false
    }

    async fn janitor(&self, stop: CancellationToken) {
        let cfg = &self.inner.cfg;
        let gauge_every = Duration::from_secs(5).min(cfg.janitor_interval);
        let mut last_expiry = Instant::now() - cfg.janitor_interval;
        loop {
            if last_expiry.elapsed() >= cfg.janitor_interval {
                last_expiry = Instant::now();
                match self.store().expire(now_ms()).await {
                    Ok(0) => {}
                    Ok(n) => tracing::info!(jobs = n, "expired jobs deleted"),
                    Err(e) => tracing::warn!(error = %e, "deleting expired jobs failed"),
                }
            }
            self.update_gauges().await;
            tokio::select! {
                _ = tokio::time::sleep(gauge_every) => {}
                _ = stop.cancelled() => return,
            }
        }
    }

    async fn update_gauges(&self) {
        if let Ok(depth) = self.store().queue_depth().await {
            metrics::gauge!("pulso_job_queue_items").set(depth.items as f64);
            metrics::gauge!("pulso_job_queue_jobs").set(depth.jobs as f64);
        }
        if let Ok(counts) = self.store().count_by_status().await {
            for s in JobStatus::ALL {
                let n = counts.iter().find(|(k, _)| *k == s).map_or(0, |(_, n)| *n);
                metrics::gauge!("pulso_jobs", "state" => s.as_str()).set(n as f64);
            }
        }
    }
}
