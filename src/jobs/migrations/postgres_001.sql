-- pulso job store, version 1 (PostgreSQL)
CREATE TABLE IF NOT EXISTS jobs (
    id              TEXT PRIMARY KEY,
    owner           TEXT NOT NULL DEFAULT '',
    status          TEXT NOT NULL,
    total           BIGINT NOT NULL,
    completed       BIGINT NOT NULL DEFAULT 0,
    failed_items    BIGINT NOT NULL DEFAULT 0,
    created_ms      BIGINT NOT NULL,
    started_ms      BIGINT,
    finished_ms     BIGINT,
    expires_ms      BIGINT,
    idempotency_key TEXT,
    body_sha256     TEXT NOT NULL
);
CREATE UNIQUE INDEX IF NOT EXISTS jobs_idempotency ON jobs (owner, idempotency_key)
    WHERE idempotency_key IS NOT NULL;
CREATE INDEX IF NOT EXISTS jobs_expiry ON jobs (expires_ms) WHERE expires_ms IS NOT NULL;
CREATE TABLE IF NOT EXISTS chunks (
    job_id      TEXT NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    chunk       INTEGER NOT NULL,
    first_idx   BIGINT NOT NULL,
    n_items     INTEGER NOT NULL,
    payload     BYTEA NOT NULL,
    state       TEXT NOT NULL,
    lease_owner TEXT,
    lease_until BIGINT,
    PRIMARY KEY (job_id, chunk)
);
CREATE INDEX IF NOT EXISTS chunks_claimable ON chunks (state, lease_until);
CREATE TABLE IF NOT EXISTS results (
    job_id TEXT NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    idx    BIGINT NOT NULL,
    ok     BOOLEAN NOT NULL,
    body   TEXT NOT NULL,
    PRIMARY KEY (job_id, idx)
);
-- results and payloads are written once and read whole: store them out of line without
-- pglz compression (compressing ~40 KB step responses costs more than it saves here)
ALTER TABLE results ALTER COLUMN body SET STORAGE EXTERNAL;
ALTER TABLE chunks ALTER COLUMN payload SET STORAGE EXTERNAL;
