#!/usr/bin/env bash
# Soak: minutes of mixed load (c2d, 1 000-point step, margins, echo; wrk -t2 -c64) on the
# release server, its resident memory (VmRSS) sampled every 30 s. COMPARE_BIN=other/pulso
# soaks a second binary side by side (same load, same time) for a before/after.
#   bench/soak.sh [MINUTES]
set -euo pipefail
cd "$(dirname "$0")/.."
MIN=${1:-3}
BIN=${BIN:-target/release/pulso}
[ -x "$BIN" ] || cargo build --release
command -v wrk >/dev/null || { apt-get update -qq && apt-get install -y -qq wrk >/dev/null; }
TMP=$(mktemp -d)
PIDS=()
trap 'for p in "${PIDS[@]}"; do kill $p 2>/dev/null; done; wait 2>/dev/null || true; rm -rf "$TMP"' EXIT
cat > "$TMP/mix.lua" <<'LUA'
local bodies = {
  {"/v1/c2d", '{"system":{"num":[1,-2],"den":[1,3,20]},"ts":0.1,"method":"zoh"}'},
  {"/v1/step", '{"system":{"num":[8,18,32],"den":[1,6,14,24]},"t_final":8,"n_points":1000}'},
  {"/v1/margins", '{"system":{"num":[25],"den":[1,10,10,10]}}'},
  {"/v1/echo", '{"a":[1,2,3]}'},
}
local i = 0
request = function()
  i = i + 1
  local b = bodies[(i % #bodies) + 1]
  return wrk.format("POST", b[1], {["Content-Type"] = "application/json"}, b[2])
end
LUA
names=(); ports=()
start() { # name binary port
  RUST_LOG=warn "$2" serve --http-addr 127.0.0.1:$3 --grpc-addr 127.0.0.1:$(( $3 + 1 )) --max-concurrency 1024 &
  PIDS+=($!); names+=("$1"); ports+=($3)
  for _ in $(seq 1 100); do "$BIN" healthcheck --url http://127.0.0.1:$3/healthz 2>/dev/null && break; sleep 0.1; done
}
start pulso "$BIN" 18680
[ -n "${COMPARE_BIN:-}" ] && start before "$COMPARE_BIN" 18690
rss() { awk '/VmRSS/ {print $2}' /proc/$1/status; }
echo "load: $(uptime)"
WPIDS=()
for i in "${!names[@]}"; do
  wrk -t2 -c64 -d$(( MIN * 60 ))s -s "$TMP/mix.lua" http://127.0.0.1:${ports[$i]} > "$TMP/wrk.$i" &
  WPIDS+=($!)
done
for t in $(seq 0 30 $(( MIN * 60 ))); do
  line="t=${t}s"
  for i in "${!names[@]}"; do line+="  ${names[$i]} RSS $(rss ${PIDS[$i]}) KB"; done
  echo "$line"
  [ $t -lt $(( MIN * 60 )) ] && sleep 30
done
for p in "${WPIDS[@]}"; do wait $p || true; done
for i in "${!names[@]}"; do echo "${names[$i]}: $(grep -E 'Requests/sec|requests in' "$TMP/wrk.$i" | tr -s ' ' | tr '\n' ' ')"; echo "${names[$i]} final RSS $(rss ${PIDS[$i]}) KB"; done
echo "load: $(uptime)"
