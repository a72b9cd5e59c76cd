//! The embedded job store: one SQLite file (WAL mode) under the data directory.
//!
//! One process owns the file (a single container with a volume): at start-up the leases
//! of chunks that a killed process held are released at once, instead of waiting for them
//! to expire. Every call runs on the blocking pool; the connection sits behind a mutex
//! (SQLite has one writer anyway, and WAL keeps the file consistent across `kill -9`).

use std::path::Path;
use std::sync::{Arc, Mutex};

use rusqlite::{Connection, OptionalExtension, params};

use super::store::{
    ClaimedChunk, ItemResult, JobRecord, JobStatus, JobStore, NewJob, QueueDepth, StoreError,
    StoreFuture, Submitted,
};

/// Schema versions, applied in order at start-up.
const MIGRATIONS: &[&str] = &[include_str!("migrations/sqlite_001.sql")];

/// The SQLite engine.
#[derive(Clone)]
pub struct SqliteStore {
    conn: Arc<Mutex<Connection>>,
}

const JOB_COLUMNS: &str = "id, owner, status, total, completed, failed_items, created_ms, \
    started_ms, finished_ms, expires_ms, idempotency_key, body_sha256";

fn job_from_row(r: &rusqlite::Row<'_>) -> rusqlite::Result<(JobRecord, String)> {
    let status: String = r.get(2)?;
    Ok((
        JobRecord {
            id: r.get(0)?,
            owner: r.get(1)?,
            status: JobStatus::Queued,
            total: r.get::<_, i64>(3)? as u64,
            completed: r.get::<_, i64>(4)? as u64,
            failed_items: r.get::<_, i64>(5)? as u64,
            created_ms: r.get(6)?,
            started_ms: r.get(7)?,
            finished_ms: r.get(8)?,
            expires_ms: r.get(9)?,
            idempotency_key: r.get(10)?,
            body_sha256: r.get(11)?,
        },
        status,
    ))
}

fn finish_row(row: Option<(JobRecord, String)>) -> Result<Option<JobRecord>, StoreError> {
    match row {
        None => Ok(None),
        Some((mut rec, status)) => {
            rec.status = JobStatus::parse(&status)?;
            Ok(Some(rec))
        }
    }
}

fn load_job(conn: &Connection, id: &str) -> Result<Option<JobRecord>, StoreError> {
    let row = conn
        .query_row(
            &format!("SELECT {JOB_COLUMNS} FROM jobs WHERE id = ?1"),
            params![id],
            job_from_row,
        )
        .optional()?;
    finish_row(row)
}

impl SqliteStore {
    /// Opens (or creates) `dir/pulso-jobs.sqlite3`, migrates it and releases stale leases.
    pub fn open(dir: &Path) -> Result<SqliteStore, StoreError> {
        std::fs::create_dir_all(dir).map_err(|e| {
            StoreError(format!(
                "cannot create the data directory {}: {e}",
                dir.display()
            ))
        })?;
        let path = dir.join("pulso-jobs.sqlite3");
        let conn = Connection::open(&path)?;
        // reads of large results come from the OS page cache without a copy per page
        // (file-backed memory, not the process's heap)
        conn.pragma_update(None, "mmap_size", MMAP_BYTES)?;
        let store = Self::init(conn)?;
        // the WAL is copied into the database by the checkpointer, off the store's lock
        {
            let writer = store.lock()?;
            writer.pragma_update(None, "wal_autocheckpoint", 0)?;
            writer.pragma_update(None, "journal_size_limit", WAL_KEEP_BYTES)?;
        }
        spawn_checkpointer(&path, Arc::downgrade(&store.conn))?;
        Ok(store)
    }

    fn lock(&self) -> Result<std::sync::MutexGuard<'_, Connection>, StoreError> {
        self.conn
            .lock()
            .map_err(|_| StoreError("the SQLite connection is poisoned".into()))
    }

    /// A private in-memory database (tests, `--job-store memory`).
    pub fn in_memory() -> Result<SqliteStore, StoreError> {
        Self::init(Connection::open_in_memory()?)
    }

    fn init(conn: Connection) -> Result<SqliteStore, StoreError> {
        conn.busy_timeout(std::time::Duration::from_secs(5))?;
        conn.pragma_update(None, "journal_mode", "WAL")?;
        conn.pragma_update(None, "synchronous", "NORMAL")?;
        conn.pragma_update(None, "foreign_keys", "ON")?;
        // deleted rows are overwritten, and their pages can be handed back to the file
        // system ([`reclaim`]); an older database file is converted once (VACUUM)
        conn.pragma_update(None, "secure_delete", "ON")?;
        let auto_vacuum: i64 = conn.query_row("PRAGMA auto_vacuum", [], |r| r.get(0))?;
        if auto_vacuum != AUTO_VACUUM_INCREMENTAL {
            conn.pragma_update(None, "auto_vacuum", AUTO_VACUUM_INCREMENTAL)?;
            conn.execute_batch("VACUUM")?;
        }
        migrate(&conn)?;
        conn.execute(
            "UPDATE chunks SET state = 'pending', lease_owner = NULL, lease_until = NULL \
             WHERE state = 'leased'",
            [],
        )?;
        Ok(SqliteStore {
            conn: Arc::new(Mutex::new(conn)),
        })
    }

    fn run<T: Send + 'static>(
        &self,
        f: impl FnOnce(&mut Connection) -> Result<T, StoreError> + Send + 'static,
    ) -> StoreFuture<'static, T> {
        let conn = self.conn.clone();
        Box::pin(async move {
            tokio::task::spawn_blocking(move || {
                let mut guard = conn
                    .lock()
                    .map_err(|_| StoreError("the SQLite connection is poisoned".into()))?;
                f(&mut guard)
            })
            .await
            .map_err(|e| StoreError(format!("the store task failed: {e}")))?
        })
    }
}

/// `mmap_size` of the file store: up to this many bytes of the database are read through
/// a memory map.
const MMAP_BYTES: i64 = 256 << 20;
/// How often the checkpointer looks at the WAL.
const CHECKPOINT_EVERY: std::time::Duration = std::time::Duration::from_millis(500);
/// While chunks run, the WAL is copied into the database only once it is this large.
const WAL_CAP_BYTES: u64 = 256 << 20;
/// After a checkpoint the WAL file is cut back to this size (`journal_size_limit`).
const WAL_KEEP_BYTES: i64 = 64 << 20;

/// The checkpointer: SQLite's automatic checkpoint would copy the WAL into the database
/// inside a committing transaction, under the store's lock, in the middle of a job (for
/// result-heavy jobs a third of the store's time: `perf`, BENCHMARKS.md). Instead a thread
/// with its own connection runs `PRAGMA wal_checkpoint(PASSIVE)` — which never blocks the
/// writer or the readers — every [`CHECKPOINT_EVERY`] when no chunk is leased, or when the
/// WAL has grown past [`WAL_CAP_BYTES`] anyway. It stops when the store is dropped.
/// Durability is the WAL's either way (`synchronous = NORMAL`: a committed chunk survives a
/// killed process; the WAL is replayed at the next open).
fn spawn_checkpointer(
    path: &Path,
    store: std::sync::Weak<Mutex<Connection>>,
) -> Result<(), StoreError> {
    let conn = Connection::open(path)?;
    conn.busy_timeout(std::time::Duration::from_secs(5))?;
    let wal = path.with_extension("sqlite3-wal");
    std::thread::Builder::new()
        .name("pulso-checkpoint".into())
        .spawn(move || {
            while store.strong_count() > 0 {
                std::thread::sleep(CHECKPOINT_EVERY);
                let wal_bytes = std::fs::metadata(&wal).map_or(0, |m| m.len());
                if wal_bytes == 0 {
                    continue;
                }
                let running = conn
                    .query_row(
                        "SELECT EXISTS (SELECT 1 FROM chunks WHERE state = 'leased')",
                        [],
                        |r| r.get::<_, bool>(0),
                    )
                    .unwrap_or(true);
                if running && wal_bytes < WAL_CAP_BYTES {
                    continue;
                }
                if let Err(e) = conn.query_row("PRAGMA wal_checkpoint(PASSIVE)", [], |_| Ok(())) {
                    tracing::warn!(error = %e, "a WAL checkpoint failed; retrying later");
                }
            }
        })
        .map_err(|e| StoreError(format!("cannot start the checkpointer: {e}")))?;
    Ok(())
}

/// `PRAGMA auto_vacuum` value of incremental vacuuming (free pages are kept in the file
/// until `PRAGMA incremental_vacuum` truncates them off).
const AUTO_VACUUM_INCREMENTAL: i64 = 2;

/// Gives the pages freed by a deletion back to the file system (the file shrinks; with
/// `secure_delete` the deleted content was already overwritten), and checkpoints the WAL so
/// no copy of the deleted pages stays in it.
fn reclaim(conn: &Connection) -> Result<(), StoreError> {
    // each step of the pragma frees one page: step it to the end
    let mut vacuum = conn.prepare("PRAGMA incremental_vacuum")?;
    let mut steps = vacuum.query([])?;
    while steps.next()?.is_some() {}
    // a checkpoint that cannot complete now (a reader holds the WAL) is retried by the next
    // deletion or SQLite's automatic checkpoints; it is not an error of the deletion
    let _ = conn.query_row("PRAGMA wal_checkpoint(TRUNCATE)", [], |_| Ok(()));
    Ok(())
}

fn migrate(conn: &Connection) -> Result<(), StoreError> {
    conn.execute_batch("CREATE TABLE IF NOT EXISTS schema_version (version INTEGER NOT NULL)")?;
    let current: i64 = conn.query_row(
        "SELECT COALESCE(MAX(version), 0) FROM schema_version",
        [],
        |r| r.get(0),
    )?;
    for (i, sql) in MIGRATIONS.iter().enumerate() {
        let v = i as i64 + 1;
        if v > current {
            let tx = conn.unchecked_transaction()?;
            tx.execute_batch(sql)?;
            tx.execute(
                "INSERT INTO schema_version (version) VALUES (?1)",
                params![v],
            )?;
            tx.commit()?;
        }
    }
    Ok(())
}

impl JobStore for SqliteStore {
    fn engine(&self) -> &'static str {
        "sqlite"
    }

    fn submit(&self, job: NewJob) -> StoreFuture<'_, Submitted> {
        self.run(move |conn| {
            let tx = conn.transaction_with_behavior(rusqlite::TransactionBehavior::Immediate)?;
            let rec = &job.record;
            if let Some(key) = &rec.idempotency_key {
                let row = tx
                    .query_row(
                        &format!(
                            "SELECT {JOB_COLUMNS} FROM jobs WHERE owner = ?1 AND idempotency_key = ?2"
                        ),
                        params![rec.owner, key],
                        job_from_row,
                    )
                    .optional()?;
                if let Some(existing) = finish_row(row)? {
                    return Ok(if existing.body_sha256 == rec.body_sha256 {
                        Submitted::Existing(existing)
                    } else {
                        Submitted::Conflict(existing)
                    });
                }
            }
            tx.execute(
                "INSERT INTO jobs (id, owner, status, total, created_ms, idempotency_key, body_sha256) \
                 VALUES (?1, ?2, 'queued', ?3, ?4, ?5, ?6)",
                params![
                    rec.id,
                    rec.owner,
                    rec.total as i64,
                    rec.created_ms,
                    rec.idempotency_key,
                    rec.body_sha256
                ],
            )?;
            {
                let mut ins = tx.prepare(
                    "INSERT INTO chunks (job_id, chunk, first_idx, n_items, payload, state) \
                     VALUES (?1, ?2, ?3, ?4, ?5, 'pending')",
                )?;
                for (i, c) in job.chunks.iter().enumerate() {
                    ins.execute(params![
                        rec.id,
                        i as i64,
                        c.first_idx as i64,
                        c.n_items as i64,
                        c.payload
                    ])?;
                }
            }
            let stored = load_job(&tx, &rec.id)?
                .ok_or_else(|| StoreError("the new job vanished".into()))?;
            tx.commit()?;
            Ok(Submitted::Created(stored))
        })
    }

    fn find_by_key<'a>(
        &'a self,
        owner: &'a str,
        key: &'a str,
    ) -> StoreFuture<'a, Option<JobRecord>> {
        let (owner, key) = (owner.to_string(), key.to_string());
        self.run(move |conn| {
            let row = conn
                .query_row(
                    &format!(
                        "SELECT {JOB_COLUMNS} FROM jobs WHERE owner = ?1 AND idempotency_key = ?2"
                    ),
                    params![owner, key],
                    job_from_row,
                )
                .optional()?;
            finish_row(row)
        })
    }

    fn get<'a>(&'a self, id: &'a str) -> StoreFuture<'a, Option<JobRecord>> {
        let id = id.to_string();
        self.run(move |conn| load_job(conn, &id))
    }

    fn results<'a>(
        &'a self,
        id: &'a str,
        offset: u64,
        limit: u64,
    ) -> StoreFuture<'a, Vec<(u64, String)>> {
        let id = id.to_string();
        self.run(move |conn| {
            let mut q = conn.prepare_cached(
                "SELECT idx, body FROM results WHERE job_id = ?1 AND idx >= ?2 AND idx < ?3 \
                 ORDER BY idx",
            )?;
            let end = offset.saturating_add(limit).min(i64::MAX as u64);
            let rows = q.query_map(params![id, offset as i64, end as i64], |r| {
                Ok((r.get::<_, i64>(0)? as u64, r.get::<_, String>(1)?))
            })?;
            Ok(rows.collect::<Result<Vec<_>, _>>()?)
        })
    }

    fn cancel<'a>(
        &'a self,
        id: &'a str,
        now_ms: i64,
        retention_ms: i64,
    ) -> StoreFuture<'a, Option<JobRecord>> {
        let id = id.to_string();
        self.run(move |conn| {
            let tx = conn.transaction_with_behavior(rusqlite::TransactionBehavior::Immediate)?;
            let n = tx.execute(
                "UPDATE jobs SET status = 'cancelled', finished_ms = ?2, expires_ms = ?2 + ?3 \
                 WHERE id = ?1 AND status IN ('queued', 'running')",
                params![id, now_ms, retention_ms],
            )?;
            if n > 0 {
                tx.execute(
                    "UPDATE chunks SET state = 'cancelled' WHERE job_id = ?1 AND state = 'pending'",
                    params![id],
                )?;
            }
            let rec = load_job(&tx, &id)?;
            tx.commit()?;
            Ok(rec)
        })
    }

    fn claim<'a>(
        &'a self,
        worker: &'a str,
        now_ms: i64,
        lease_ms: i64,
    ) -> StoreFuture<'a, Option<ClaimedChunk>> {
        let worker = worker.to_string();
        self.run(move |conn| {
            let tx = conn.transaction_with_behavior(rusqlite::TransactionBehavior::Immediate)?;
            let claimed = tx
                .query_row(
                    "UPDATE chunks SET state = 'leased', lease_owner = ?1, lease_until = ?2 + ?3 \
                     WHERE rowid = (SELECT c.rowid FROM chunks c JOIN jobs j ON j.id = c.job_id \
                        WHERE (c.state = 'pending' OR (c.state = 'leased' AND c.lease_until < ?2)) \
                          AND j.status IN ('queued', 'running') \
                        ORDER BY j.created_ms, c.job_id, c.chunk LIMIT 1) \
                     RETURNING job_id, chunk, first_idx, n_items, payload",
                    params![worker, now_ms, lease_ms],
                    |r| {
                        Ok(ClaimedChunk {
                            job_id: r.get(0)?,
                            chunk: r.get(1)?,
                            first_idx: r.get::<_, i64>(2)? as u64,
                            n_items: r.get::<_, i64>(3)? as u32,
                            payload: r.get(4)?,
                        })
                    },
                )
                .optional()?;
            if let Some(c) = &claimed {
                tx.execute(
                    "UPDATE jobs SET status = 'running', started_ms = COALESCE(started_ms, ?2) \
                     WHERE id = ?1 AND status = 'queued'",
                    params![c.job_id, now_ms],
                )?;
            }
            tx.commit()?;
            Ok(claimed)
        })
    }

    fn renew<'a>(
        &'a self,
        chunk: &'a ClaimedChunk,
        worker: &'a str,
        until_ms: i64,
    ) -> StoreFuture<'a, bool> {
        let (job, n, worker) = (chunk.job_id.clone(), chunk.chunk, worker.to_string());
        self.run(move |conn| {
            let k = conn.execute(
                "UPDATE chunks SET lease_until = ?4 WHERE job_id = ?1 AND chunk = ?2 \
                 AND state = 'leased' AND lease_owner = ?3",
                params![job, n, worker, until_ms],
            )?;
            Ok(k > 0)
        })
    }

    fn complete<'a>(
        &'a self,
        chunk: &'a ClaimedChunk,
        results: Vec<ItemResult>,
        now_ms: i64,
        retention_ms: i64,
    ) -> StoreFuture<'a, ()> {
        let (job, n) = (chunk.job_id.clone(), chunk.chunk);
        self.run(move |conn| {
            let tx = conn.transaction_with_behavior(rusqlite::TransactionBehavior::Immediate)?;
            let exists: bool = tx.query_row(
                "SELECT EXISTS (SELECT 1 FROM chunks WHERE job_id = ?1 AND chunk = ?2)",
                params![job, n],
                |r| r.get(0),
            )?;
            if !exists {
                // the job was deleted while this chunk computed
                return Ok(());
            }
            let status: String =
                tx.query_row("SELECT status FROM jobs WHERE id = ?1", params![job], |r| {
                    r.get(0)
                })?;
            if status == "cancelled" {
                // cancelled while this chunk computed: the job's record is final
                tx.execute(
                    "UPDATE chunks SET state = 'cancelled', lease_owner = NULL, lease_until = NULL \
                     WHERE job_id = ?1 AND chunk = ?2",
                    params![job, n],
                )?;
                tx.commit()?;
                return Ok(());
            }
            let (mut inserted, mut failed) = (0i64, 0i64);
            {
                let mut ins = tx.prepare_cached(
                    "INSERT INTO results (job_id, idx, ok, body) VALUES (?1, ?2, ?3, ?4) \
                     ON CONFLICT DO NOTHING",
                )?;
                for r in &results {
                    let k = ins.execute(params![job, r.idx as i64, r.ok, r.body])? as i64;
                    inserted += k;
                    if !r.ok {
                        failed += k;
                    }
                }
            }
            tx.execute(
                "UPDATE jobs SET completed = completed + ?2, failed_items = failed_items + ?3 \
                 WHERE id = ?1",
                params![job, inserted, failed],
            )?;
            tx.execute(
                "UPDATE chunks SET state = 'done', lease_owner = NULL, lease_until = NULL \
                 WHERE job_id = ?1 AND chunk = ?2",
                params![job, n],
            )?;
            let left: i64 = tx.query_row(
                "SELECT COUNT(*) FROM chunks WHERE job_id = ?1 AND state IN ('pending', 'leased')",
                params![job],
                |r| r.get(0),
            )?;
            if left == 0 {
                tx.execute(
                    "UPDATE jobs SET status = 'succeeded', finished_ms = ?2, expires_ms = ?2 + ?3 \
                     WHERE id = ?1 AND status IN ('queued', 'running')",
                    params![job, now_ms, retention_ms],
                )?;
            }
            tx.commit()?;
            Ok(())
        })
    }

    fn delete<'a>(&'a self, id: &'a str) -> StoreFuture<'a, bool> {
        let id = id.to_string();
        self.run(move |conn| {
            // chunks and results go with the row (ON DELETE CASCADE)
            let n = conn.execute("DELETE FROM jobs WHERE id = ?1", params![id])?;
            if n > 0 {
                reclaim(conn)?;
            }
            Ok(n > 0)
        })
    }

    fn expire(&self, now_ms: i64) -> StoreFuture<'_, u64> {
        self.run(move |conn| {
            let n = conn.execute(
                "DELETE FROM jobs WHERE expires_ms IS NOT NULL AND expires_ms <= ?1",
                params![now_ms],
            )?;
            if n > 0 {
                reclaim(conn)?;
            }
            Ok(n as u64)
        })
    }

    fn queue_depth(&self) -> StoreFuture<'_, QueueDepth> {
        self.run(|conn| {
            let (jobs, items): (i64, i64) = conn.query_row(
                "SELECT COUNT(*), COALESCE(SUM(total - completed), 0) FROM jobs \
                 WHERE status IN ('queued', 'running')",
                [],
                |r| Ok((r.get(0)?, r.get(1)?)),
            )?;
            Ok(QueueDepth {
                jobs: jobs as u64,
                items: items.max(0) as u64,
            })
        })
    }

    fn owner_depth<'a>(&'a self, owner: &'a str) -> StoreFuture<'a, QueueDepth> {
        let owner = owner.to_string();
        self.run(move |conn| {
            let (jobs, items): (i64, i64) = conn.query_row(
                "SELECT COUNT(*), COALESCE(SUM(total - completed), 0) FROM jobs \
                 WHERE owner = ?1 AND status IN ('queued', 'running')",
                params![owner],
                |r| Ok((r.get(0)?, r.get(1)?)),
            )?;
            Ok(QueueDepth {
                jobs: jobs as u64,
                items: items.max(0) as u64,
            })
        })
    }

    fn count_by_status(&self) -> StoreFuture<'_, Vec<(JobStatus, u64)>> {
        self.run(|conn| {
            let mut q = conn.prepare_cached("SELECT status, COUNT(*) FROM jobs GROUP BY status")?;
            let rows = q.query_map([], |r| Ok((r.get::<_, String>(0)?, r.get::<_, i64>(1)?)))?;
            let mut out = Vec::new();
            for row in rows {
                let (s, n) = row?;
                out.push((JobStatus::parse(&s)?, n as u64));
            }
            Ok(out)
        })
    }
}
