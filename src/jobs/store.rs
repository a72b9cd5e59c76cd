//! The job store: one trait, two engines ([`super::sqlite`], [`super::postgres`]).
//!
//! A job is its row (status and counters), its input cut into chunks (the NDJSON lines of
//! `first_idx .. first_idx + n_items`, each chunk claimed by one worker under a lease), and
//! its results keyed by `(job, item index)`. Completing a chunk inserts its results with
//! "on conflict do nothing" and adds to `completed` only the rows really inserted, in one
//! transaction with the chunk's `done` mark: a chunk re-run after a lost lease can never
//! duplicate or drop a result, and the counters stay exact.

use std::future::Future;
use std::pin::Pin;

use serde::Serialize;

/// A boxed store future (the trait is object safe: `Arc<dyn JobStore>`).
pub type StoreFuture<'a, T> = Pin<Box<dyn Future<Output = Result<T, StoreError>> + Send + 'a>>;

/// A failure of the storage engine (not of an item).
#[derive(Debug, thiserror::Error)]
#[error("job store: {0}")]
pub struct StoreError(pub String);

impl From<rusqlite::Error> for StoreError {
    fn from(e: rusqlite::Error) -> Self {
        StoreError(e.to_string())
    }
}

impl From<tokio_postgres::Error> for StoreError {
    fn from(e: tokio_postgres::Error) -> Self {
        StoreError(e.to_string())
    }
}

/// Where a job is in its life.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum JobStatus {
    /// Accepted, no item started.
    Queued,
    /// At least one chunk claimed.
    Running,
    /// Every item has its result (items may have failed: see `failed_items`).
    Succeeded,
    /// The job could not be run (its stored input is unreadable).
    Failed,
    /// Cancelled: items not started were not run.
    Cancelled,
}

impl JobStatus {
    /// The stored (and JSON) name.
    pub fn as_str(self) -> &'static str {
        match self {
            JobStatus::Queued => "queued",
            JobStatus::Running => "running",
            JobStatus::Succeeded => "succeeded",
            JobStatus::Failed => "failed",
            JobStatus::Cancelled => "cancelled",
        }
    }

    /// Parses a stored name.
    pub fn parse(s: &str) -> Result<JobStatus, StoreError> {
        Ok(match s {
            "queued" => JobStatus::Queued,
            "running" => JobStatus::Running,
            "succeeded" => JobStatus::Succeeded,
            "failed" => JobStatus::Failed,
            "cancelled" => JobStatus::Cancelled,
            other => return Err(StoreError(format!("unknown job status '{other}'"))),
        })
    }

    /// No more items will run.
    pub fn is_terminal(self) -> bool {
        matches!(
            self,
            JobStatus::Succeeded | JobStatus::Failed | JobStatus::Cancelled
        )
    }

    /// Every status (for the per-state gauge).
    pub const ALL: [JobStatus; 5] = [
        JobStatus::Queued,
        JobStatus::Running,
        JobStatus::Succeeded,
        JobStatus::Failed,
        JobStatus::Cancelled,
    ];
}

/// A job's row.
#[derive(Clone, Debug, PartialEq)]
pub struct JobRecord {
    /// The job id (UUID).
    pub id: String,
    /// The API key label that submitted it ("" without authentication).
    pub owner: String,
    /// Its status.
    pub status: JobStatus,
    /// Items submitted.
    pub total: u64,
    /// Items with a result.
    pub completed: u64,
    /// Items whose result is an error.
    pub failed_items: u64,
    /// Unix milliseconds of acceptance.
    pub created_ms: i64,
    /// Unix milliseconds of the first claim.
    pub started_ms: Option<i64>,
    /// Unix milliseconds of the end (succeeded or cancelled).
    pub finished_ms: Option<i64>,
    /// Unix milliseconds after which the job and its results are deleted.
    pub expires_ms: Option<i64>,
    /// The client's idempotency key.
    pub idempotency_key: Option<String>,
    /// SHA-256 (hex) of the submitted body.
    pub body_sha256: String,
}

/// One chunk of a new job's input.
#[derive(Clone, Debug)]
pub struct NewChunk {
    /// Index of its first item.
    pub first_idx: u64,
    /// Its items.
    pub n_items: u32,
    /// The items' NDJSON lines joined by `\n`.
    pub payload: Vec<u8>,
}

/// A job to store.
#[derive(Clone, Debug)]
pub struct NewJob {
    /// Its row (status `queued`, counters 0).
    pub record: JobRecord,
    /// Its input.
    pub chunks: Vec<NewChunk>,
}

/// The outcome of a submission.
#[derive(Clone, Debug)]
pub enum Submitted {
    /// A new job.
    Created(JobRecord),
    /// The idempotency key names an existing job with the same body.
    Existing(JobRecord),
    /// The idempotency key names an existing job with a different body.
    Conflict(JobRecord),
}

/// A claimed chunk.
#[derive(Clone, Debug)]
pub struct ClaimedChunk {
    /// Its job.
    pub job_id: String,
    /// Its number within the job.
    pub chunk: i64,
    /// Index of its first item.
    pub first_idx: u64,
    /// Its items.
    pub n_items: u32,
    /// The NDJSON lines.
    pub payload: Vec<u8>,
}

/// One item's result, ready to store.
#[derive(Clone, Debug)]
pub struct ItemResult {
    /// The item's index in the job.
    pub idx: u64,
    /// Whether the item succeeded.
    pub ok: bool,
    /// The result line (`{"id", "ok", "result" | "error"}`), JSON.
    pub body: String,
}

/// Items waiting or running, over all jobs (the bounded queue).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct QueueDepth {
    /// Jobs queued or running.
    pub jobs: u64,
    /// Their items without a result yet.
    pub items: u64,
}

/// The storage engine behind the jobs.
pub trait JobStore: Send + Sync {
    /// The engine's name (`sqlite`, `postgres`), for logs.
    fn engine(&self) -> &'static str;

    /// Stores a job atomically, or finds the existing one with the same owner and
    /// idempotency key.
    fn submit(&self, job: NewJob) -> StoreFuture<'_, Submitted>;

    /// The job of `owner` submitted with this idempotency key.
    fn find_by_key<'a>(
        &'a self,
        owner: &'a str,
        key: &'a str,
    ) -> StoreFuture<'a, Option<JobRecord>>;

    /// The job's row.
    fn get<'a>(&'a self, id: &'a str) -> StoreFuture<'a, Option<JobRecord>>;

    /// The stored results with `offset <= idx < offset + limit`, by index.
    fn results<'a>(
        &'a self,
        id: &'a str,
        offset: u64,
        limit: u64,
    ) -> StoreFuture<'a, Vec<(u64, String)>>;

    /// Cancels a queued or running job (chunks not claimed are never run); returns the row
    /// after the change (unchanged when already terminal).
    fn cancel<'a>(
        &'a self,
        id: &'a str,
        now_ms: i64,
        retention_ms: i64,
    ) -> StoreFuture<'a, Option<JobRecord>>;

    /// Claims the oldest runnable chunk (pending, or leased with an expired lease) of a
    /// queued or running job for `worker` until `now + lease`.
    fn claim<'a>(
        &'a self,
        worker: &'a str,
        now_ms: i64,
        lease_ms: i64,
    ) -> StoreFuture<'a, Option<ClaimedChunk>>;

    /// Extends the lease of a chunk still held by `worker`; false when it was lost.
    fn renew<'a>(
        &'a self,
        chunk: &'a ClaimedChunk,
        worker: &'a str,
        until_ms: i64,
    ) -> StoreFuture<'a, bool>;

    /// Stores a chunk's results (each index at most once), marks the chunk done, updates
    /// the counters by the rows really inserted, and finishes the job when no chunk is
    /// left. A chunk whose job was deleted or cancelled meanwhile stores nothing (and is no
    /// error): a cancelled job's counters and results never change afterwards.
    fn complete<'a>(
        &'a self,
        chunk: &'a ClaimedChunk,
        results: Vec<ItemResult>,
        now_ms: i64,
        retention_ms: i64,
    ) -> StoreFuture<'a, ()>;

    /// Deletes a job with its input chunks and results (whatever its status; a chunk a
    /// worker still computes is then dropped by [`JobStore::complete`]) and gives the space
    /// back; false when there was no such job.
    fn delete<'a>(&'a self, id: &'a str) -> StoreFuture<'a, bool>;

    /// Deletes the jobs (and results) expired at `now`; returns how many.
    fn expire(&self, now_ms: i64) -> StoreFuture<'_, u64>;

    /// Jobs and items waiting or running.
    fn queue_depth(&self) -> StoreFuture<'_, QueueDepth>;

    /// Jobs and items waiting or running of one owner.
    fn owner_depth<'a>(&'a self, owner: &'a str) -> StoreFuture<'a, QueueDepth>;

    /// Jobs per status (for the gauge).
    fn count_by_status(&self) -> StoreFuture<'_, Vec<(JobStatus, u64)>>;
}

/// Unix time in milliseconds.
pub fn now_ms() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_millis() as i64)
        .unwrap_or(0)
}
