#!/usr/bin/env bash
# Load benchmark of the release server, every figure from ONE run so the ratios hold on a
# shared machine: requests/s and p50/p99 at concurrency 1, 16 and 64 for a no-op route
# (POST /v1/echo with the c2d body: the HTTP + JSON stack's own limit; GET /healthz is
# reported too), /v1/c2d (zoh, 2nd order), /v1/step (1 000
# points with info) and /v1/margins over HTTP (wrk), and the same over gRPC (the
# grpc_load bench client; the no-op is grpc.health.v1 Check). Writes bench/results.json and
# prints a Markdown table for BENCHMARKS.md.
#   bench/load.sh [SECONDS_PER_POINT]
set -euo pipefail
cd "$(dirname "$0")/.."
SECS=${1:-8}
if ! command -v wrk >/dev/null 2>&1; then
  echo "installing wrk (apt)"; apt-get update -qq && apt-get install -y -qq wrk >/dev/null
fi
cargo build --release -q
cargo bench --bench grpc_load --no-run -q 2>/dev/null
GRPC_LOAD=$(ls -t target/release/deps/grpc_load-* | grep -v '\.d$' | head -1)
BIN=target/release/pulso
PORT_H=18480; PORT_G=18481
RUST_LOG=warn "$BIN" serve --http-addr 127.0.0.1:$PORT_H --grpc-addr 127.0.0.1:$PORT_G --max-concurrency 1024 &
PID=$!
trap 'kill $PID 2>/dev/null; wait $PID 2>/dev/null || true' EXIT
for _ in $(seq 1 100); do "$BIN" healthcheck --url http://127.0.0.1:$PORT_H/healthz 2>/dev/null && break; sleep 0.1; done
TMP=$(mktemp -d)
post_lua() { # $1 body
  cat > "$TMP/post.lua" <<LUA
wrk.method = "POST"
wrk.body = '$1'
wrk.headers["Content-Type"] = "application/json"
LUA
  echo "$TMP/post.lua"
}
C2D='{"system":{"num":[1,-2],"den":[1,3,20]},"ts":0.1,"method":"zoh"}'
STEP='{"system":{"num":[8,18,32],"den":[1,6,14,24]},"t_final":8,"n_points":1000}'
MARG='{"system":{"num":[25],"den":[1,10,10,10]}}'
to_ms() { # wrk latency like 1.23ms / 456.00us / 1.2s
  awk -v v="$1" 'BEGIN{ if (v ~ /us$/) {sub(/us$/,"",v); print v/1000} else if (v ~ /ms$/) {sub(/ms$/,"",v); print v+0} else if (v ~ /s$/) {sub(/s$/,"",v); print v*1000} else print v }'
}
RESULTS="["
run_http() { # name path concurrency [lua]
  local name=$1 path=$2 c=$3 lua=${4:-}
  local t=$(( c < 2 ? 1 : 2 ))
  local out
  if [ -n "$lua" ]; then out=$(wrk -t$t -c$c -d${SECS}s --latency -s "$lua" "http://127.0.0.1:$PORT_H$path"); else out=$(wrk -t$t -c$c -d${SECS}s --latency "http://127.0.0.1:$PORT_H$path"); fi
  local rps=$(echo "$out" | awk '/Requests\/sec/ {print $2}')
  local p50=$(to_ms "$(echo "$out" | awk '$1=="50%" {print $2}')")
  local p99=$(to_ms "$(echo "$out" | awk '$1=="99%" {print $2}')")
  local non2xx=$(echo "$out" | awk '/Non-2xx/ {print $4}')
  RESULTS+="{\"door\":\"http\",\"name\":\"$name\",\"concurrency\":$c,\"rps\":$rps,\"p50_ms\":$p50,\"p99_ms\":$p99,\"non_2xx\":${non2xx:-0}},"
  printf '%-6s %-10s c=%-3s %10s req/s  p50 %8s ms  p99 %8s ms  non-2xx %s\n' http "$name" "$c" "$rps" "$p50" "$p99" "${non2xx:-0}"
}
run_grpc() { # name rpc concurrency
  local out
  out=$("$GRPC_LOAD" 127.0.0.1:$PORT_G "$2" "$3" "$SECS")
  RESULTS+="{\"door\":\"grpc\",\"name\":\"$1\",$(echo "$out" | sed 's/^{//; s/}$//')},"
  printf '%-6s %-10s c=%-3s %s\n' grpc "$1" "$3" "$out"
}
for c in 1 16 64; do
  run_http health /healthz $c
  run_http noop /v1/echo $c "$(post_lua "$C2D")"
  run_http c2d /v1/c2d $c "$(post_lua "$C2D")"
  run_http step1000 /v1/step $c "$(post_lua "$STEP")"
  run_http margins /v1/margins $c "$(post_lua "$MARG")"
done
for c in 1 16 64; do
  run_grpc noop health $c
  run_grpc c2d c2d $c
  run_grpc step1000 step $c
  run_grpc margins margins $c
done
RESULTS="${RESULTS%,}]"
echo "$RESULTS" > bench/results.json
python3 - "$RESULTS" <<'PY'
import json, sys
rows = json.loads(sys.argv[1])
def get(door, name, c):
    return next(r for r in rows if r["door"] == door and r["name"] == name and r["concurrency"] == c)
print("\n| door | route | c | req/s | p50 ms | p99 ms |\n|---|---|---|---|---|---|")
for r in rows:
    print(f"| {r['door']} | {r['name']} | {r['concurrency']} | {r['rps']:.0f} | {r['p50_ms']:.3f} | {r['p99_ms']:.3f} |")
for door, noop in (("http", "noop"), ("http", "health"), ("grpc", "noop")):
    n, c, s = get(door, noop, 64), get(door, "c2d", 64), get(door, "step1000", 64)
    print(f"\n{door} at c=64 against {noop}: c2d/noop req/s = {c['rps']/n['rps']:.2f} (target >= 0.70), c2d p99 / noop p99 = {c['p99_ms']/n['p99_ms']:.2f} (target <= 1.5), step/noop req/s = {s['rps']/n['rps']:.2f} (target >= 0.25)")
PY
