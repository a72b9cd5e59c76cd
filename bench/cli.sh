#!/usr/bin/env bash
# The offline CLI benchmark (bench/cli.py): pulso batch on one compute thread, end to end
# through pipes, beside python-control in-process. Makes (once) a venv with python-control
# from PyPI at $PULSO_BENCH_VENV (default /tmp/pulso-bench-venv).
#   bench/cli.sh [cli.py options, e.g. --baseline-bin OTHER_PULSO]
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-target/release/pulso}
[ -x "$BIN" ] || cargo build --release
VENV=${PULSO_BENCH_VENV:-/tmp/pulso-bench-venv}
if ! "$VENV/bin/python" -c 'import control' 2>/dev/null; then
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install -q control==0.10.2 numpy scipy
fi
echo "load: $(uptime)"
"$VENV/bin/python" bench/cli.py --bin "$BIN" "$@"
echo "load: $(uptime)"
