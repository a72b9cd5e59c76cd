#!/usr/bin/env bash
# Interleaved A/B of `pulso batch` binaries through pipes (issue 17): for one kind of work,
# RUNS rounds of `cat F | BIN batch | cat >/dev/null` for each binary in turn
# (RAYON_NUM_THREADS=1, 20 000 items as bench/cli.py writes them), then the min and median
# µs per item of each. On a noisy machine the interleaving keeps the comparison fair.
#   bench/cli-ab.sh c2d|step|margins RUNS BIN [BIN...]
set -euo pipefail
op=$1; runs=$2; shift 2
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
python3 - "$op" "$TMP/items.jsonl" <<'PY'
import json, sys
work = {
    "c2d": {"system": {"num": [1, -2], "den": [1, 3, 20]}, "ts": 0.1, "method": "zoh"},
    "step": {"system": {"num": [8, 18, 32], "den": [1, 6, 14, 24]}, "t_final": 8, "n_points": 1000},
    "margins": {"system": {"num": [25], "den": [1, 10, 10, 10]}},
}
op, path = sys.argv[1], sys.argv[2]
with open(path, "w") as f:
    for i in range(20000):
        f.write(json.dumps({"id": i, "op": op, "params": work[op]}) + "\n")
PY
for i in $(seq "$runs"); do
  for k in $(seq $#); do
    bin=${!k}
    s=$(date +%s%N)
    cat "$TMP/items.jsonl" | RAYON_NUM_THREADS=1 "$bin" batch 2>/dev/null | cat > /dev/null
    e=$(date +%s%N)
    echo $(( (e - s) / 20000 )) >> "$TMP/t.$k"
  done
done
for k in $(seq $#); do
  sort -n "$TMP/t.$k" | awk -v b="${!k}" -v op="$op" '{a[NR]=$1} END {printf "%s %s: min %.2f median %.2f us/item (%d runs)\n", op, b, a[1]/1000, a[int((NR+1)/2)]/1000, NR}'
done
