#!/usr/bin/env bash
# Offline grading throughput: N student answers to c2d problems (scripts/grading_example.py)
# graded by the release binary, `pulso batch < answers > grades`; prints items/s (best of
# RUNS) and the score distribution by answer kind.
#   bench/grade.sh [N=10000] [RUNS=3]
set -euo pipefail
cd "$(dirname "$0")/.."
N=${1:-10000}
RUNS=${2:-3}
TARGET=${CARGO_TARGET_DIR:-target}
cargo build --release -q
BIN="$TARGET/release/pulso"
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
python3 scripts/grading_example.py "$N" > "$TMP/answers.ndjson"
best=""
for _ in $(seq 1 "$RUNS"); do
  start=$(date +%s.%N)
  "$BIN" batch < "$TMP/answers.ndjson" > "$TMP/grades.ndjson"
  end=$(date +%s.%N)
  secs=$(awk -v a="$start" -v b="$end" 'BEGIN{print b-a}')
  if [ -z "$best" ] || awk -v s="$secs" -v b="$best" 'BEGIN{exit !(s<b)}'; then best=$secs; fi
done
lines=$(wc -l < "$TMP/grades.ndjson")
awk -v n="$lines" -v s="$best" 'BEGIN{printf "graded %d answers in %.3f s: %.0f items/s\n", n, s, n/s}'
python3 - "$TMP/grades.ndjson" <<'PY'
import collections, json, sys
by = collections.defaultdict(lambda: [0, 0])
for line in open(sys.argv[1]):
    d = json.loads(line)
    kind = d["id"].split("/")[-1]
    by[kind][0] += 1
    by[kind][1] += d["ok"] and d["result"]["score"] == 1.0
for k in sorted(by):
    print(f"  {k:12s} {by[k][0]:6d} answers, {by[k][1]:6d} scored 1.0")
PY
