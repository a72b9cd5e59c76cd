//! The shared job store: PostgreSQL, for several replicas on one database.
//!
//! Workers of every replica claim chunks with `SELECT ... FOR UPDATE SKIP LOCKED` and a
//! lease; a replica that dies mid-chunk stops renewing, its lease expires and another
//! replica re-runs the chunk (its results are keyed by `(job, idx)`, so nothing doubles).
//! Batched writes: a chunk's results go in one `INSERT ... SELECT FROM unnest(...)`.
//! A small pool of connections (each behind an async mutex, reconnected when closed).
//!
//! PostgreSQL being down never stops the process: [`PgStore::open`] only parses the URL,
//! the schema is migrated on the first connection that succeeds, and every operation made
//! while the server is unreachable fails with a [`StoreError`] (the job routes turn it into
//! 503 with Retry-After; the synchronous routes never touch the store). A connection
//! attempt gives up after [`DEFAULT_CONNECT_TIMEOUT`] unless the URL sets
//! `connect_timeout`.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use tokio::sync::{Mutex, OnceCell};
use tokio_postgres::{Client, Config, NoTls, Row};

use super::store::{
    ClaimedChunk, ItemResult, JobRecord, JobStatus, JobStore, NewJob, QueueDepth, StoreError,
    StoreFuture, Submitted,
};

/// Schema versions, applied in order at start-up (under an advisory lock, so replicas
/// starting together migrate once).
const MIGRATIONS: &[&str] = &[include_str!("migrations/postgres_001.sql")];

/// The advisory lock key of the migrations.
const MIGRATION_LOCK: i64 = 0x7075_6c73_6f00_0001;

/// Connections per process.
const POOL: usize = 4;

/// How long one connection attempt may take when the URL sets no `connect_timeout`
/// (a server that is down behind a black-holing network would otherwise hold a
/// submission for the kernel's TCP timeout, minutes).
pub const DEFAULT_CONNECT_TIMEOUT: Duration = Duration::from_secs(5);

/// The PostgreSQL engine.
pub struct PgStore {
    config: Config,
    conns: Vec<Mutex<Option<Client>>>,
    next: AtomicUsize,
    /// Set once the migrations ran (on the first connection that succeeded).
    migrated: OnceCell<()>,
}

const JOB_COLUMNS: &str = "id, owner, status, total, completed, failed_items, created_ms, \
    started_ms, finished_ms, expires_ms, idempotency_key, body_sha256";

fn job_from_row(r: &Row) -> Result<JobRecord, StoreError> {
    Ok(JobRecord {
        id: r.try_get(0)?,
        owner: r.try_get(1)?,
        status: JobStatus::parse(r.try_get::<_, &str>(2)?)?,
        total: r.try_get::<_, i64>(3)? as u64,
        completed: r.try_get::<_, i64>(4)? as u64,
        failed_items: r.try_get::<_, i64>(5)? as u64,
        created_ms: r.try_get(6)?,
        started_ms: r.try_get(7)?,
        finished_ms: r.try_get(8)?,
        expires_ms: r.try_get(9)?,
        idempotency_key: r.try_get(10)?,
        body_sha256: r.try_get(11)?,
    })
}

async fn connect(config: &Config) -> Result<Client, StoreError> {
    let (client, connection) = config.connect(NoTls).await?;
    tokio::spawn(async move {
        if let Err(e) = connection.await {
            tracing::warn!(error = %e, "a PostgreSQL connection closed");
        }
    });
    Ok(client)
}

/// The URL without its password, for logs.
pub fn redact(url: &str) -> String {
    match (url.find("://"), url.rfind('@')) {
        (Some(s), Some(at)) if at > s => {
            let cred = &url[s + 3..at];
            match cred.find(':') {
                Some(c) => format!("{}{}:***{}", &url[..s + 3], &cred[..c], &url[at..]),
                None => url.to_string(),
            }
        }
        _ => url.to_string(),
    }
}

impl PgStore {
    /// A store on `url` without connecting: fails only on a URL that cannot be parsed.
    /// The first operation connects (and migrates); while the server is unreachable
    /// every operation fails with a [`StoreError`].
    pub fn open(url: &str) -> Result<PgStore, StoreError> {
        let mut config: Config = url.parse().map_err(|e| {
            StoreError(format!(
                "the PostgreSQL URL {} cannot be parsed: {e}",
                redact(url)
            ))
        })?;
        if config.get_connect_timeout().is_none() {
            config.connect_timeout(DEFAULT_CONNECT_TIMEOUT);
        }
        Ok(PgStore {
            config,
            conns: (0..POOL).map(|_| Mutex::new(None)).collect(),
            next: AtomicUsize::new(0),
            migrated: OnceCell::new(),
        })
    }

    /// [`PgStore::open`], then connects and migrates at once: fails when the server is
    /// unreachable.
    pub async fn connect(url: &str) -> Result<PgStore, StoreError> {
        let store = PgStore::open(url)?;
        store.check().await?;
        Ok(store)
    }

    /// Connects (migrating on the first success) and runs `SELECT 1`.
    pub async fn check(&self) -> Result<(), StoreError> {
        self.with(async |client| {
            client.simple_query("SELECT 1").await?;
            Ok(())
        })
        .await
    }

    /// Runs `f` on a pooled connection (reconnecting a closed one; migrating the schema
    /// first when no connection has done it yet).
    async fn with<T>(
        &self,
        f: impl AsyncFnOnce(&mut Client) -> Result<T, StoreError>,
    ) -> Result<T, StoreError> {
        let i = self.next.fetch_add(1, Ordering::Relaxed) % self.conns.len();
        let mut slot = self.conns[i].lock().await;
        if slot.as_ref().is_none_or(|c| c.is_closed()) {
            *slot = Some(connect(&self.config).await?);
        }
        let Some(client) = slot.as_mut() else {
            return Err(StoreError("no PostgreSQL connection".into()));
        };
        self.migrated
            .get_or_try_init(|| migrate(&mut *client))
            .await?;
        f(client).await
    }
}

async fn migrate(client: &mut Client) -> Result<(), StoreError> {
    let tx = client.transaction().await?;
    tx.execute("SELECT pg_advisory_xact_lock($1)", &[&MIGRATION_LOCK])
        .await?;
    tx.batch_execute("CREATE TABLE IF NOT EXISTS schema_version (version INTEGER NOT NULL)")
        .await?;
    let current: i32 = tx
        .query_one("SELECT COALESCE(MAX(version), 0) FROM schema_version", &[])
        .await?
        .try_get(0)?;
    for (i, sql) in MIGRATIONS.iter().enumerate() {
        let v = i as i32 + 1;
        if v > current {
            tx.batch_execute(sql).await?;
            tx.execute("INSERT INTO schema_version (version) VALUES ($1)", &[&v])
                .await?;
        }
    }
    tx.commit().await?;
    Ok(())
}

async fn load_job(
    c: &impl tokio_postgres::GenericClient,
    id: &str,
) -> Result<Option<JobRecord>, StoreError> {
    let row = c
        .query_opt(
            &format!("SELECT {JOB_COLUMNS} FROM jobs WHERE id = $1"),
            &[&id],
        )
        .await?;
    row.as_ref().map(job_from_row).transpose()
}

impl JobStore for PgStore {
    fn engine(&self) -> &'static str {
        "postgres"
    }

    fn submit(&self, job: NewJob) -> StoreFuture<'_, Submitted> {
        Box::pin(self.with(async move |client| {
            let tx = client.transaction().await?;
            let rec = &job.record;
            let inserted = tx
                .execute(
                    "INSERT INTO jobs (id, owner, status, total, created_ms, idempotency_key, body_sha256) \
                     VALUES ($1, $2, 'queued', $3, $4, $5, $6) \
                     ON CONFLICT (owner, idempotency_key) WHERE idempotency_key IS NOT NULL DO NOTHING",
                    &[
                        &rec.id,
                        &rec.owner,
                        &(rec.total as i64),
                        &rec.created_ms,
                        &rec.idempotency_key,
                        &rec.body_sha256,
                    ],
                )
                .await?;
            if inserted == 0 {
                let row = tx
                    .query_one(
                        &format!(
                            "SELECT {JOB_COLUMNS} FROM jobs WHERE owner = $1 AND idempotency_key = $2"
                        ),
                        &[&rec.owner, &rec.idempotency_key],
                    )
                    .await?;
                let existing = job_from_row(&row)?;
                tx.rollback().await?;
                return Ok(if existing.body_sha256 == rec.body_sha256 {
                    Submitted::Existing(existing)
                } else {
                    Submitted::Conflict(existing)
                });
            }
            let numbers: Vec<i32> = (0..job.chunks.len() as i32).collect();
            let firsts: Vec<i64> = job.chunks.iter().map(|c| c.first_idx as i64).collect();
            let counts: Vec<i32> = job.chunks.iter().map(|c| c.n_items as i32).collect();
            let payloads: Vec<&[u8]> = job.chunks.iter().map(|c| c.payload.as_slice()).collect();
            tx.execute(
                "INSERT INTO chunks (job_id, chunk, first_idx, n_items, payload, state) \
                 SELECT $1, u.chunk, u.first_idx, u.n_items, u.payload, 'pending' \
                 FROM unnest($2::int[], $3::bigint[], $4::int[], $5::bytea[]) \
                   AS u(chunk, first_idx, n_items, payload)",
                &[&rec.id, &numbers, &firsts, &counts, &payloads],
            )
            .await?;
            let stored = load_job(&tx, &rec.id)
                .await?
                .ok_or_else(|| StoreError("the new job vanished".into()))?;
            tx.commit().await?;
            Ok(Submitted::Created(stored))
        }))
    }

    fn find_by_key<'a>(
        &'a self,
        owner: &'a str,
        key: &'a str,
    ) -> StoreFuture<'a, Option<JobRecord>> {
        Box::pin(self.with(async move |client| {
            let row = client
                .query_opt(
                    &format!(
                        "SELECT {JOB_COLUMNS} FROM jobs WHERE owner = $1 AND idempotency_key = $2"
                    ),
                    &[&owner, &key],
                )
                .await?;
            row.as_ref().map(job_from_row).transpose()
        }))
    }

    fn get<'a>(&'a self, id: &'a str) -> StoreFuture<'a, Option<JobRecord>> {
        Box::pin(self.with(async move |client| load_job(client, id).await))
    }

    fn results<'a>(
        &'a self,
        id: &'a str,
        offset: u64,
        limit: u64,
    ) -> StoreFuture<'a, Vec<(u64, String)>> {
        Box::pin(self.with(async move |client| {
            let end = offset.saturating_add(limit).min(i64::MAX as u64) as i64;
            let rows = client
                .query(
                    "SELECT idx, body FROM results WHERE job_id = $1 AND idx >= $2 AND idx < $3 \
                     ORDER BY idx",
                    &[&id, &(offset as i64), &end],
                )
                .await?;
            rows.iter()
                .map(|r| Ok((r.try_get::<_, i64>(0)? as u64, r.try_get::<_, String>(1)?)))
                .collect()
        }))
    }

    fn cancel<'a>(
        &'a self,
        id: &'a str,
        now_ms: i64,
        retention_ms: i64,
    ) -> StoreFuture<'a, Option<JobRecord>> {
        Box::pin(self.with(async move |client| {
            let tx = client.transaction().await?;
            let n = tx
                .execute(
                    "UPDATE jobs SET status = 'cancelled', finished_ms = $2, expires_ms = $3 \
                     WHERE id = $1 AND status IN ('queued', 'running')",
                    &[&id, &now_ms, &(now_ms + retention_ms)],
                )
                .await?;
            if n > 0 {
                tx.execute(
                    "UPDATE chunks SET state = 'cancelled' WHERE job_id = $1 AND state = 'pending'",
                    &[&id],
                )
                .await?;
            }
            let rec = load_job(&tx, id).await?;
            tx.commit().await?;
            Ok(rec)
        }))
    }

    fn claim<'a>(
        &'a self,
        worker: &'a str,
        now_ms: i64,
        lease_ms: i64,
    ) -> StoreFuture<'a, Option<ClaimedChunk>> {
        Box::pin(self.with(async move |client| {
            let tx = client.transaction().await?;
            let row = tx
                .query_opt(
                    "WITH pick AS ( \
                        SELECT c.job_id, c.chunk FROM chunks c JOIN jobs j ON j.id = c.job_id \
                        WHERE (c.state = 'pending' OR (c.state = 'leased' AND c.lease_until < $2)) \
                          AND j.status IN ('queued', 'running') \
                        ORDER BY j.created_ms, c.job_id, c.chunk LIMIT 1 \
                        FOR UPDATE OF c SKIP LOCKED) \
                     UPDATE chunks SET state = 'leased', lease_owner = $1, lease_until = $3 \
                     FROM pick WHERE chunks.job_id = pick.job_id AND chunks.chunk = pick.chunk \
                     RETURNING chunks.job_id, chunks.chunk, chunks.first_idx, chunks.n_items, chunks.payload",
                    &[&worker, &now_ms, &(now_ms + lease_ms)],
                )
                .await?;
            let claimed = match row {
                None => None,
                Some(r) => Some(ClaimedChunk {
                    job_id: r.try_get(0)?,
                    chunk: r.try_get::<_, i32>(1)? as i64,
                    first_idx: r.try_get::<_, i64>(2)? as u64,
                    n_items: r.try_get::<_, i32>(3)? as u32,
                    payload: r.try_get(4)?,
                }),
            };
            if let Some(c) = &claimed {
                tx.execute(
                    "UPDATE jobs SET status = 'running', started_ms = COALESCE(started_ms, $2) \
                     WHERE id = $1 AND status = 'queued'",
                    &[&c.job_id, &now_ms],
                )
                .await?;
            }
            tx.commit().await?;
            Ok(claimed)
        }))
    }

    fn renew<'a>(
        &'a self,
        chunk: &'a ClaimedChunk,
        worker: &'a str,
        until_ms: i64,
    ) -> StoreFuture<'a, bool> {
        Box::pin(self.with(async move |client| {
            let n = client
                .execute(
                    "UPDATE chunks SET lease_until = $4 WHERE job_id = $1 AND chunk = $2 \
                     AND state = 'leased' AND lease_owner = $3",
                    &[&chunk.job_id, &(chunk.chunk as i32), &worker, &until_ms],
                )
                .await?;
            Ok(n > 0)
        }))
    }

    fn complete<'a>(
        &'a self,
        chunk: &'a ClaimedChunk,
        results: Vec<ItemResult>,
        now_ms: i64,
        retention_ms: i64,
    ) -> StoreFuture<'a, ()> {
        Box::pin(self.with(async move |client| {
            let tx = client.transaction().await?;
            // the chunk row, locked against a concurrent deletion of its job
            let held = tx
                .query_opt(
                    "SELECT 1 FROM chunks WHERE job_id = $1 AND chunk = $2 FOR UPDATE",
                    &[&chunk.job_id, &(chunk.chunk as i32)],
                )
                .await?;
            if held.is_none() {
                // the job was deleted while this chunk computed
                return Ok(());
            }
            // the job row, locked so that a cancel commits wholly before or after this chunk
            let status: String = tx
                .query_one(
                    "SELECT status FROM jobs WHERE id = $1 FOR UPDATE",
                    &[&chunk.job_id],
                )
                .await?
                .try_get(0)?;
            if status == "cancelled" {
                // cancelled while this chunk computed: the job's record is final
                tx.execute(
                    "UPDATE chunks SET state = 'cancelled', lease_owner = NULL, lease_until = NULL \
                     WHERE job_id = $1 AND chunk = $2",
                    &[&chunk.job_id, &(chunk.chunk as i32)],
                )
                .await?;
                tx.commit().await?;
                return Ok(());
            }
            let idx: Vec<i64> = results.iter().map(|r| r.idx as i64).collect();
            let ok: Vec<bool> = results.iter().map(|r| r.ok).collect();
            let body: Vec<&str> = results.iter().map(|r| r.body.as_str()).collect();
            let counts = tx
                .query_one(
                    "WITH ins AS ( \
                        INSERT INTO results (job_id, idx, ok, body) \
                        SELECT $1, u.idx, u.ok, u.body FROM unnest($2::bigint[], $3::bool[], $4::text[]) \
                          AS u(idx, ok, body) \
                        ON CONFLICT DO NOTHING RETURNING ok) \
                     SELECT COUNT(*), COUNT(*) FILTER (WHERE NOT ok) FROM ins",
                    &[&chunk.job_id, &idx, &ok, &body],
                )
                .await?;
            let inserted: i64 = counts.try_get(0)?;
            let failed: i64 = counts.try_get(1)?;
            tx.execute(
                "UPDATE jobs SET completed = completed + $2, failed_items = failed_items + $3 \
                 WHERE id = $1",
                &[&chunk.job_id, &inserted, &failed],
            )
            .await?;
            tx.execute(
                "UPDATE chunks SET state = 'done', lease_owner = NULL, lease_until = NULL \
                 WHERE job_id = $1 AND chunk = $2",
                &[&chunk.job_id, &(chunk.chunk as i32)],
            )
            .await?;
            let left: i64 = tx
                .query_one(
                    "SELECT COUNT(*) FROM chunks WHERE job_id = $1 AND state IN ('pending', 'leased')",
                    &[&chunk.job_id],
                )
                .await?
                .try_get(0)?;
            if left == 0 {
                tx.execute(
                    "UPDATE jobs SET status = 'succeeded', finished_ms = $2, expires_ms = $3 \
                     WHERE id = $1 AND status IN ('queued', 'running')",
                    &[&chunk.job_id, &now_ms, &(now_ms + retention_ms)],
                )
                .await?;
            }
            tx.commit().await?;
            Ok(())
        }))
    }

    fn delete<'a>(&'a self, id: &'a str) -> StoreFuture<'a, bool> {
        // chunks and results go with the row (ON DELETE CASCADE); autovacuum makes the
        // space of the dead rows reusable
        Box::pin(self.with(async move |client| {
            Ok(client
                .execute("DELETE FROM jobs WHERE id = $1", &[&id])
                .await?
                > 0)
        }))
    }

    fn expire(&self, now_ms: i64) -> StoreFuture<'_, u64> {
        Box::pin(self.with(async move |client| {
            Ok(client
                .execute(
                    "DELETE FROM jobs WHERE expires_ms IS NOT NULL AND expires_ms <= $1",
                    &[&now_ms],
                )
                .await?)
        }))
    }

    fn queue_depth(&self) -> StoreFuture<'_, QueueDepth> {
        Box::pin(self.with(async move |client| {
            let r = client
                .query_one(
                    "SELECT COUNT(*), COALESCE(SUM(total - completed), 0)::bigint FROM jobs \
                     WHERE status IN ('queued', 'running')",
                    &[],
                )
                .await?;
            Ok(QueueDepth {
                jobs: r.try_get::<_, i64>(0)? as u64,
                items: r.try_get::<_, i64>(1)?.max(0) as u64,
            })
        }))
    }

    fn owner_depth<'a>(&'a self, owner: &'a str) -> StoreFuture<'a, QueueDepth> {
        Box::pin(self.with(async move |client| {
            let r = client
                .query_one(
                    "SELECT COUNT(*), COALESCE(SUM(total - completed), 0)::bigint FROM jobs \
                     WHERE owner = $1 AND status IN ('queued', 'running')",
                    &[&owner],
                )
                .await?;
            Ok(QueueDepth {
                jobs: r.try_get::<_, i64>(0)? as u64,
                items: r.try_get::<_, i64>(1)?.max(0) as u64,
            })
        }))
    }

    fn count_by_status(&self) -> StoreFuture<'_, Vec<(JobStatus, u64)>> {
        Box::pin(self.with(async move |client| {
            let rows = client
                .query("SELECT status, COUNT(*) FROM jobs GROUP BY status", &[])
                .await?;
            rows.iter()
                .map(|r| {
                    Ok((
                        JobStatus::parse(r.try_get::<_, &str>(0)?)?,
                        r.try_get::<_, i64>(1)? as u64,
                    ))
                })
                .collect()
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::redact;

    #[test]
    fn passwords_are_redacted() {
        assert_eq!(
            redact("postgres://u:secret@127.0.0.1:5432/db"),
            "postgres://u:***@127.0.0.1:5432/db"
        );
        assert_eq!(redact("postgres://u@h/db"), "postgres://u@h/db");
    }
}
