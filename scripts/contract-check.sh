#!/usr/bin/env bash
# The HTTP contract as tools read it (issue 19): openapi-spec-validator on the served
# /openapi.json, schemathesis (every check, the stateful phase, a fixed seed, a bounded
# number of examples) against the release server on loopback, once with API keys off and
# once on, and a Python client generated from the document by openapi-python-client
# calling c2d. Fails on any finding. Everything it starts it stops by PID.
#
#   scripts/contract-check.sh [BIN]        (default target/release/pulso)
#
# Environment: PULSO_CI_VENV (the CI venv, default target/ci-venv), CONTRACT_SEED,
# CONTRACT_EXAMPLES (examples per operation and phase), CONTRACT_REPORT (report dir).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
BIN=${1:-$ROOT/target/release/pulso}
VENV=${PULSO_CI_VENV:-$ROOT/target/ci-venv}
SEED=${CONTRACT_SEED:-20261215}
EXAMPLES=${CONTRACT_EXAMPLES:-100}
REPORT=${CONTRACT_REPORT:-$ROOT/target/contract-report}
WORK=$(mktemp -d /tmp/pulso-contract.XXXXXX)
PIDS=()
cleanup() {
  for p in "${PIDS[@]:-}"; do
    [ -n "$p" ] && kill "$p" 2>/dev/null || true
  done
  for p in "${PIDS[@]:-}"; do
    [ -n "$p" ] && wait "$p" 2>/dev/null || true
  done
  rm -rf "$WORK"
}
trap cleanup EXIT

step() { printf '\n==> %s\n' "$*"; }

[ -x "$BIN" ] || { echo "no server binary at $BIN (cargo build --release)" >&2; exit 2; }
if [ ! -x "$VENV/bin/python" ]; then
  python3 -m venv "$VENV"
fi
"$VENV/bin/pip" install --quiet --disable-pip-version-check schemathesis openapi-spec-validator openapi-python-client
PY=$VENV/bin/python
free_port() { "$PY" -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1]); s.close()'; }

# start_server NAME [ARGS...]: a release server on loopback with its own data directory;
# sets BASE and SERVER_PID
start_server() {
  local name=$1
  shift
  local http grpc
  http=$(free_port)
  grpc=$(free_port)
  mkdir -p "$WORK/$name"
  PULSO_DATA_DIR=$WORK/$name RUST_LOG=warn "$BIN" serve --http-addr "127.0.0.1:$http" --grpc-addr "127.0.0.1:$grpc" "$@" \
    >"$WORK/$name.log" 2>&1 &
  SERVER_PID=$!
  PIDS+=("$SERVER_PID")
  BASE=http://127.0.0.1:$http
  for _ in $(seq 1 100); do
    if "$BIN" healthcheck --url "$BASE/healthz" 2>/dev/null; then return 0; fi
    sleep 0.1
  done
  "$BIN" healthcheck --url "$BASE/healthz"
}

stop_server() {
  kill -TERM "$SERVER_PID"
  wait "$SERVER_PID" || true
  local keep=()
  for p in "${PIDS[@]}"; do
    [ "$p" != "$SERVER_PID" ] && keep+=("$p")
  done
  PIDS=("${keep[@]:-}")
}

# schemathesis NAME [ARGS...]: every check and phase (examples, coverage, fuzzing,
# stateful) against BASE; a finding fails the script
schemathesis_run() {
  local name=$1
  shift
  step "schemathesis ($name): all checks, phases examples,coverage,fuzzing,stateful, seed $SEED, $EXAMPLES examples per operation"
  (cd "$WORK" && "$VENV/bin/schemathesis" --config-file "$ROOT/scripts/schemathesis.toml" --no-color \
    run "$BASE/openapi.json" \
    --checks all \
    --phases examples,coverage,fuzzing,stateful \
    --seed "$SEED" \
    --max-examples "$EXAMPLES" \
    --workers 2 \
    --request-timeout 30 \
    --report junit --report-dir "$REPORT/$name" \
    "$@") 2>&1 | tee "$WORK/schemathesis-$name.txt" | tail -n 60
  local rc=${PIPESTATUS[0]}
  if [ "$rc" -ne 0 ]; then
    echo "schemathesis ($name) found problems (exit $rc); the server log:" >&2
    tail -n 20 "$WORK/$name.log" >&2 || true
    exit 1
  fi
}

step "release server, API keys off"
start_server open

step "openapi-spec-validator on $BASE/openapi.json"
curl -fsS "$BASE/openapi.json" -o "$WORK/openapi.json"
"$VENV/bin/openapi-spec-validator" "$WORK/openapi.json"
# the committed copy is the served one
"$PY" - "$WORK/openapi.json" "$ROOT/openapi.json" <<'EOF'
import json, sys
served, committed = (json.load(open(p)) for p in sys.argv[1:3])
if served != committed:
    sys.exit("the served /openapi.json differs from the committed openapi.json")
EOF
echo "the served document validates and equals openapi.json"

step "a client generated from the document (openapi-python-client) calls c2d"
# (no formatter hooks; the generator skips the SVG answer of /v1/plot, a media type it
# does not support, and says so)
echo 'post_hooks: []' >"$WORK/generator.yaml"
"$VENV/bin/openapi-python-client" generate --path "$WORK/openapi.json" --output-path "$WORK/client/pulso_client" \
  --meta none --overwrite --config "$WORK/generator.yaml" >"$WORK/generate.log" 2>&1 || { cat "$WORK/generate.log" >&2; exit 1; }
grep -E '^(WARNING|Cannot)' "$WORK/generate.log" || true
PYTHONPATH=$WORK/client "$PY" "$ROOT/scripts/generated_client_check.py" "$BASE"

schemathesis_run keys-off
stop_server

step "release server, API keys on (--api-keys-file), rate limits on"
KEY_OUT=$("$BIN" new-key contract)
KEY=$(printf '%s\n' "$KEY_OUT" | sed -n 's/^key (give it to the client; it is not stored): //p')
printf '%s\n' "$KEY_OUT" | sed -n 's/^keys-file line (append it to PULSO_API_KEYS_FILE): //p' >"$WORK/keys"
[ -n "$KEY" ] && [ -s "$WORK/keys" ] || { echo "pulso new-key gave no key" >&2; exit 1; }
start_server keyed --api-keys-file "$WORK/keys" --rate-limit-rps 1000 --rate-limit-burst 2000
code=$(curl -s -o /dev/null -w '%{http_code}' -X POST -H 'content-type: application/json' \
  -d '{"system": "1/(s+1)", "ts": 0.1}' "$BASE/v1/c2d")
[ "$code" = 401 ] || { echo "without a key c2d answered $code, not 401" >&2; exit 1; }
schemathesis_run keys-on -H "Authorization: Bearer $KEY"
stop_server
echo
echo "contract check: no findings (reports in $REPORT)"
