#!/usr/bin/env bash
# Load benchmark of the release server against bare baselines, every figure from ONE run so
# the ratios hold on a shared machine (issue 17). Requests/s and p50/p99 at concurrency 1, 16
# and 64 for:
#   HTTP (wrk, keep-alive, Lua POST bodies):
#     bare     examples/bare_http.rs: one axum 0.8 POST route, body parsed into a
#              serde_json::Value, a fixed ~150-byte JSON answer, no middleware (the baseline)
#     health   GET /healthz;  noop  POST /v1/echo with the c2d body;
#     c2d      /v1/c2d (zoh, 2nd order); step1000 /v1/step (1 000 points with info);
#     margins  /v1/margins
#     work_*   examples/bare_http_work.rs: the bare route doing the work of c2d, step1000 and
#              margins by pulso's code (decode, api::execute, encode) with nothing else: the
#              ceiling the work leaves (work/bare), and pulso's own stack cost (pulso/work)
#   gRPC (the grpc_load bench client, one HTTP/2 connection per worker):
#     bare     examples/bare_grpc.rs: a bare tonic unary C2d answering a fixed C2dResponse
#              (same path and messages as pulso's, no layers: the baseline)
#     noop (grpc.health.v1 Check), c2d, step1000, margins against pulso.
# COMPARE_BIN=other/pulso also measures the pulso rows of a second binary (e.g. the build
# before a change), labelled before_*, interleaved in the same run; the two binaries take
# turns going first in the rounds.
# The c=64 points (the targets') are measured in ROUNDS interleaved rounds (default 3): each
# round measures the baseline and then every route, so each ratio is taken against a baseline
# measured a few seconds before it; the reported ratio is the median over the rounds (a
# single round on a shared VM moves by 10-20 %).
# The machine's load (`uptime`) is recorded before and after. Writes bench/results.json and
# prints a Markdown table and the ratios against the baselines.
#   [ROUNDS=3] bench/load.sh [SECONDS_PER_POINT]
set -euo pipefail
cd "$(dirname "$0")/.."
SECS=${1:-8}
ROUNDS=${ROUNDS:-3}
if ! command -v wrk >/dev/null 2>&1; then
  echo "installing wrk (apt)"; apt-get update -qq && apt-get install -y -qq wrk >/dev/null
fi
cargo build --release -q
cargo build --release -q --example bare_http --example bare_http_work --example bare_grpc
cargo bench --bench grpc_load --no-run -q 2>/dev/null
GRPC_LOAD=$(ls -t target/release/deps/grpc_load-* | grep -v '\.d$' | head -1)
BIN=target/release/pulso
PIDS=()
TMP=""
trap 'for p in "${PIDS[@]}"; do kill $p 2>/dev/null; done; for p in "${PIDS[@]}"; do wait $p 2>/dev/null || true; done; if [ -n "$TMP" ]; then rm -rf "$TMP"; fi' EXIT
start_pulso() { # binary http_port grpc_port
  RUST_LOG=warn "$1" serve --http-addr 127.0.0.1:$2 --grpc-addr 127.0.0.1:$3 --max-concurrency 1024 &
  PIDS+=($!)
  for _ in $(seq 1 100); do "$BIN" healthcheck --url http://127.0.0.1:$2/healthz 2>/dev/null && break; sleep 0.1; done
}
PORT_H=18480; PORT_G=18481; PORT_BH=18490; PORT_BG=18491; PORT_BW=18492; PORT_OH=18482; PORT_OG=18483
start_pulso "$BIN" $PORT_H $PORT_G
target/release/examples/bare_http 127.0.0.1:$PORT_BH > /dev/null & PIDS+=($!)
target/release/examples/bare_http_work 127.0.0.1:$PORT_BW > /dev/null & PIDS+=($!)
target/release/examples/bare_grpc 127.0.0.1:$PORT_BG > /dev/null & PIDS+=($!)
if [ -n "${COMPARE_BIN:-}" ]; then start_pulso "$COMPARE_BIN" $PORT_OH $PORT_OG; fi
sleep 0.5
TMP=$(mktemp -d)
post_lua() { # $1 body
  local f
  f="$TMP/post$(echo "$1" | md5sum | cut -c1-8).lua"
  cat > "$f" <<LUA
wrk.method = "POST"
wrk.body = '$1'
wrk.headers["Content-Type"] = "application/json"
LUA
  echo "$f"
}
C2D='{"system":{"num":[1,-2],"den":[1,3,20]},"ts":0.1,"method":"zoh"}'
STEP='{"system":{"num":[8,18,32],"den":[1,6,14,24]},"t_final":8,"n_points":1000}'
MARG='{"system":{"num":[25],"den":[1,10,10,10]}}'
to_ms() { # wrk latency like 1.23ms / 456.00us / 1.2s
  awk -v v="$1" 'BEGIN{ if (v ~ /us$/) {sub(/us$/,"",v); print v/1000} else if (v ~ /ms$/) {sub(/ms$/,"",v); print v+0} else if (v ~ /s$/) {sub(/s$/,"",v); print v*1000} else print v }'
}
LOAD_BEFORE=$(uptime)
RESULTS="["
ROUND=1
run_http() { # name port path concurrency [lua]
  local name=$1 port=$2 path=$3 c=$4 lua=${5:-}
  local t=$(( c < 2 ? 1 : 2 ))
  local out
  if [ -n "$lua" ]; then out=$(wrk -t$t -c$c -d${SECS}s --latency -s "$lua" "http://127.0.0.1:$port$path"); else out=$(wrk -t$t -c$c -d${SECS}s --latency "http://127.0.0.1:$port$path"); fi
  local rps=$(echo "$out" | awk '/Requests\/sec/ {print $2}')
  local p50=$(to_ms "$(echo "$out" | awk '$1=="50%" {print $2}')")
  local p99=$(to_ms "$(echo "$out" | awk '$1=="99%" {print $2}')")
  local non2xx=$(echo "$out" | awk '/Non-2xx/ {print $4}')
  RESULTS+="{\"door\":\"http\",\"round\":$ROUND,\"name\":\"$name\",\"concurrency\":$c,\"rps\":$rps,\"p50_ms\":$p50,\"p99_ms\":$p99,\"non_2xx\":${non2xx:-0}},"
  printf '%-6s %-16s c=%-3s %10s req/s  p50 %8s ms  p99 %8s ms  non-2xx %s\n' http "$name" "$c" "$rps" "$p50" "$p99" "${non2xx:-0}"
}
run_grpc() { # name port rpc concurrency
  local out
  out=$("$GRPC_LOAD" 127.0.0.1:$2 "$3" "$4" "$SECS")
  RESULTS+="{\"door\":\"grpc\",\"round\":$ROUND,\"name\":\"$1\",$(echo "$out" | sed 's/^{//; s/}$//')},"
  printf '%-6s %-16s c=%-3s %s\n' grpc "$1" "$4" "$out"
}
pulso_http() { # prefix port c
  run_http "${1}health" $2 /healthz $3
  run_http "${1}noop" $2 /v1/echo $3 "$(post_lua "$C2D")"
  run_http "${1}c2d" $2 /v1/c2d $3 "$(post_lua "$C2D")"
  run_http "${1}step1000" $2 /v1/step $3 "$(post_lua "$STEP")"
  run_http "${1}margins" $2 /v1/margins $3 "$(post_lua "$MARG")"
}
work_http() { # c
  run_http work_c2d $PORT_BW /v1/c2d $1 "$(post_lua "$C2D")"
  run_http work_step1000 $PORT_BW /v1/step $1 "$(post_lua "$STEP")"
  run_http work_margins $PORT_BW /v1/margins $1 "$(post_lua "$MARG")"
}
rounds_of() { if [ "$1" = 64 ]; then seq 1 "$ROUNDS"; else echo 1; fi; }
# with COMPARE_BIN, the two binaries take turns going first (odd rounds: this build first;
# even rounds: the other), so neither is always measured later in a round, when the
# machine has drifted further from the round's baseline
compare_first() { [ -n "${COMPARE_BIN:-}" ] && [ $((ROUND % 2)) -eq 0 ]; }
grpc_pulso() { # c
  run_grpc noop $PORT_G health $1
  run_grpc c2d $PORT_G c2d $1
  run_grpc step1000 $PORT_G step $1
  run_grpc margins $PORT_G margins $1
}
grpc_before() { # c
  run_grpc before_c2d $PORT_OG c2d $1
  run_grpc before_step1000 $PORT_OG step $1
}
for c in 1 16 64; do
 for ROUND in $(rounds_of $c); do
  run_http bare $PORT_BH / $c "$(post_lua "$C2D")"
  # the work baseline goes before pulso in odd rounds and after it in even ones
  if [ $((ROUND % 2)) -eq 1 ]; then work_http $c; fi
  if compare_first; then pulso_http before_ $PORT_OH $c; fi
  pulso_http "" $PORT_H $c
  if [ -n "${COMPARE_BIN:-}" ] && ! compare_first; then pulso_http before_ $PORT_OH $c; fi
  if [ $((ROUND % 2)) -eq 0 ]; then work_http $c; fi
 done
done
for c in 1 16 64; do
 for ROUND in $(rounds_of $c); do
  run_grpc bare $PORT_BG c2d $c
  if compare_first; then grpc_before $c; fi
  grpc_pulso $c
  if [ -n "${COMPARE_BIN:-}" ] && ! compare_first; then grpc_before $c; fi
 done
done
LOAD_AFTER=$(uptime)
RESULTS="${RESULTS%,}]"
python3 - "$RESULTS" "$LOAD_BEFORE" "$LOAD_AFTER" "$SECS" <<'PY'
import json, statistics, sys
rows = json.loads(sys.argv[1])
json.dump({"load_before": sys.argv[2].strip(), "load_after": sys.argv[3].strip(),
           "seconds_per_point": float(sys.argv[4]), "rows": rows},
          open("bench/results.json", "w"), indent=1)
def points(door, name, c):
    return [r for r in rows if r["door"] == door and r["name"] == name and r["concurrency"] == c]
def get(door, name, c):
    # the median of the rounds of a point
    ps = points(door, name, c)
    if not ps:
        return None
    return {k: statistics.median(p[k] for p in ps) for k in ("rps", "p50_ms", "p99_ms")} | {"n": len(ps)}
def ratio(door, name, c, key, base="bare"):
    # per round against that round's baseline, then the median over the rounds
    bare = {p["round"]: p for p in points(door, base, c)}
    rs = [p[key] / bare[p["round"]][key] for p in points(door, name, c) if p["round"] in bare]
    return (statistics.median(rs), min(rs), max(rs)) if rs else None
print(f"\nload before: {sys.argv[2].strip()}\nload after:  {sys.argv[3].strip()}")
print("\nMedians over the rounds (c=64: %s rounds):\n" % max(r["round"] for r in rows))
print("| door | route | c | req/s | p50 ms | p99 ms |\n|---|---|---|---|---|---|")
seen = []
for r in rows:
    key = (r["door"], r["name"], r["concurrency"])
    if key in seen:
        continue
    seen.append(key)
    m = get(*key)
    print(f"| {r['door']} | {r['name']} | {r['concurrency']} | {m['rps']:.0f} | {m['p50_ms']:.3f} | {m['p99_ms']:.3f} |")
print("\nAt c=64, against the bare baseline of the same door and round (median over the rounds, range in brackets):\n")
print("| door | route | req/s ratio | p99 ratio | target |\n|---|---|---|---|---|")
targets = {("http", "noop"): "req/s >= 0.90", ("http", "c2d"): "req/s >= 0.80, p99 <= 1.3",
           ("http", "step1000"): "req/s >= 0.35", ("grpc", "c2d"): "req/s >= 0.70"}
for door in ("http", "grpc"):
    for prefix in ("", "before_"):
        for name in ("health", "noop", "c2d", "step1000", "margins"):
            q = ratio(door, prefix + name, 64, "rps")
            p = ratio(door, prefix + name, 64, "p99_ms")
            if q is None or p is None:
                continue
            t = targets.get((door, name), "-") if not prefix else "-"
            print(f"| {door} | {prefix}{name} | {q[0]:.2f} ({q[1]:.2f}-{q[2]:.2f}) | {p[0]:.2f} ({p[1]:.2f}-{p[2]:.2f}) | {t} |")
print("\nAt c=64, the work baseline (examples/bare_http_work.rs): work/bare is the ceiling the work")
print("leaves of the bare route; pulso/work is pulso's own stack (median over the rounds, range):\n")
print("| route | work/bare req/s | pulso/work req/s | pulso/work p99 | before/work req/s |\n|---|---|---|---|---|")
for name in ("c2d", "step1000", "margins"):
    w = ratio("http", "work_" + name, 64, "rps")
    s = ratio("http", name, 64, "rps", base="work_" + name)
    sp = ratio("http", name, 64, "p99_ms", base="work_" + name)
    b = ratio("http", "before_" + name, 64, "rps", base="work_" + name)
    if w is None or s is None or sp is None:
        continue
    f = lambda q: f"{q[0]:.2f} ({q[1]:.2f}-{q[2]:.2f})" if q else "-"
    print(f"| {name} | {f(w)} | {f(s)} | {f(sp)} | {f(b)} |")
PY
