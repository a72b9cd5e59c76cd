#!/usr/bin/env bash
# The jobs benchmark (see bench/jobs.py): a 10 000-item result-heavy mixed job (c2d,
# feedback, margins, a quarter 1 000-point steps: ~100 MB of results) end to end on SQLite and
# on PostgreSQL, its results stream's MB/s, the job / sync batch ratio (target <= 1.5), the
# same items through the synchronous batch and the CLI. Writes bench/jobs-results.jsonl.
# Needs a release build; starts (and stops, by PID) its own
# servers and a throwaway PostgreSQL cluster on loopback ports.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-target/release/pulso}
[ -x "$BIN" ] || cargo build --release
OUT=bench/jobs-results.jsonl
: > "$OUT"
WORK=$(mktemp -d /tmp/pulso-bench-jobs.XXXXXX)
chmod 755 "$WORK"
PIDS=()
cleanup() {
  for p in "${PIDS[@]:-}"; do [ -n "$p" ] && kill "$p" 2>/dev/null || true; done
  for p in "${PIDS[@]:-}"; do [ -n "$p" ] && wait "$p" 2>/dev/null || true; done
  scripts/postgres.sh stop "$WORK/pg" >/dev/null 2>&1 || true
  rm -rf "$WORK"
}
trap cleanup EXIT
port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1]); s.close()'; }
serve() { # store -> prints the base URL; the server's PID goes to PIDS
  local h g
  h=$(port); g=$(port)
  PULSO_JOB_STORE=$1 PULSO_DATA_DIR=$WORK/data RUST_LOG=warn "$BIN" serve --http-addr 127.0.0.1:$h --grpc-addr 127.0.0.1:$g &
  PIDS+=($!)
  for _ in $(seq 1 100); do "$BIN" healthcheck --url "http://127.0.0.1:$h/healthz" 2>/dev/null && break; sleep 0.1; done
  BASE=http://127.0.0.1:$h
}
stop_last() { local p=${PIDS[-1]}; kill -TERM "$p"; wait "$p" || true; unset 'PIDS[-1]'; }

echo "load: $(uptime)"
serve sqlite
python3 bench/jobs.py --base-url "$BASE" --label "job on SQLite" --sync --bin "$BIN" --cli | tee -a "$OUT"
stop_last

PGURL=$(scripts/postgres.sh start "$WORK/pg" "$(port)")
serve "$PGURL"
python3 bench/jobs.py --base-url "$BASE" --label "job on PostgreSQL" --sync | tee -a "$OUT"
stop_last
echo "load: $(uptime)"
