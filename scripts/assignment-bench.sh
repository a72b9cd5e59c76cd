#!/usr/bin/env bash
# Times `pulso assignment grade` on a class of 300 students x 10 problems (5 c2d of a
# delayed second-order plant with a ZOH, 5 margins problems), each student submitting
# their own key (so every field is graded, systems through compare) as one JSON file.
#   scripts/assignment-bench.sh [target/release/pulso] [students]
# Prints the wall time of the grading and checks the gradebook (every student full marks).
# Then the same class over HTTP against a loopback server (SQLite job store in a temp dir):
# POST /v1/assignments/grade answered at once, and as a job (Prefer: respond-async) until
# every result is read (scripts/assignment_http_bench.py).
set -euo pipefail
BIN=${1:-target/release/pulso}
N=${2:-300}
[ -x "$BIN" ] || { echo "no binary at $BIN (cargo build --release)" >&2; exit 2; }
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
{
  echo 'id = "bench"'
  echo 'seed = 1'
  for i in 0 1 2 3 4; do
    cat <<TOML
[[problem]]
id = "c$i"
op = "c2d"
params = { system = { expr = "{K}*exp(-{tau}*s)/((s+{a})*(s+{b}))" }, ts = "{T}", method = "zoh" }
ask = { system = 2 }
[problem.variables]
K = [1, 2, 5]
a = { min = 1, max = 3, step = 0.5 }
b = { min = 4, max = 6, step = 1 }
tau = [0.5, 1.3]
T = [0.5, 1]
[[problem]]
id = "m$i"
op = "margins"
params = { system = { expr = "{K}/(s*(s+1)*(s+5))" } }
ask = { gain_margin_db = 1, phase_margin = 1, stable = 1 }
[problem.variables]
K = [2, 4, 8, 10, 12]
TOML
  done
} > "$WORK/bench.toml"
"$BIN" assignment check "$WORK/bench.toml"
mkdir "$WORK/subs"
for i in $(seq 1 "$N"); do
  "$BIN" assignment key "$WORK/bench.toml" --student "student$i@uni.edu" --format json > "$WORK/subs/s$i.json"
done
start=$(date +%s.%N)
"$BIN" assignment grade "$WORK/bench.toml" "$WORK"/subs/*.json --out "$WORK/out"
end=$(date +%s.%N)
full=$(awk -F, 'NR > 1 && $NF != 25 { bad++ } END { print bad + 0 }' "$WORK/out/gradebook.csv")
rows=$(($(wc -l < "$WORK/out/gradebook.csv") - 1))
echo "graded $rows students x 10 problems in $(awk -v s="$start" -v e="$end" 'BEGIN { printf "%.2f", e - s }') s; students without full marks: $full"
[ "$rows" -eq "$N" ] && [ "$full" -eq 0 ]

PORT=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1]); s.close()')
GPORT=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1]); s.close()')
RUST_LOG=warn PULSO_DATA_DIR="$WORK/data" "$BIN" serve --http-addr "127.0.0.1:$PORT" --grpc-addr "127.0.0.1:$GPORT" \
  --max-sync-students 100000 &
SERVER=$!
trap 'kill $SERVER 2>/dev/null; wait $SERVER 2>/dev/null; rm -rf "$WORK"' EXIT
for _ in $(seq 1 100); do "$BIN" healthcheck --url "http://127.0.0.1:$PORT/healthz" 2>/dev/null && break; sleep 0.1; done
python3 "$(dirname "$0")/assignment_http_bench.py" --base-url "http://127.0.0.1:$PORT" \
  --assignment "$WORK/bench.toml" --subs "$WORK/subs" --full 25
