-- pulso job store, version 1 (SQLite)
CREATE TABLE IF NOT EXISTS jobs (
    id              TEXT PRIMARY KEY,
    owner           TEXT NOT NULL DEFAULT '',
    status          TEXT NOT NULL,
    total           INTEGER NOT NULL,
    completed       INTEGER NOT NULL DEFAULT 0,
    failed_items    INTEGER NOT NULL DEFAULT 0,
    created_ms      INTEGER NOT NULL,
    started_ms      INTEGER,
    finished_ms     INTEGER,
    expires_ms      INTEGER,
    idempotency_key TEXT,
    body_sha256     TEXT NOT NULL
);
CREATE UNIQUE INDEX IF NOT EXISTS jobs_idempotency ON jobs (owner, idempotency_key)
    WHERE idempotency_key IS NOT NULL;
CREATE INDEX IF NOT EXISTS jobs_expiry ON jobs (expires_ms) WHERE expires_ms IS NOT NULL;
CREATE TABLE IF NOT EXISTS chunks (
    job_id      TEXT NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    chunk       INTEGER NOT NULL,
    first_idx   INTEGER NOT NULL,
    n_items     INTEGER NOT NULL,
    payload     BLOB NOT NULL,
    state       TEXT NOT NULL,
    lease_owner TEXT,
    lease_until INTEGER,
    PRIMARY KEY (job_id, chunk)
);
CREATE INDEX IF NOT EXISTS chunks_claimable ON chunks (state, lease_until);
CREATE TABLE IF NOT EXISTS results (
    job_id TEXT NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    idx    INTEGER NOT NULL,
    ok     INTEGER NOT NULL,
    body   TEXT NOT NULL,
    PRIMARY KEY (job_id, idx)
) WITHOUT ROWID;
