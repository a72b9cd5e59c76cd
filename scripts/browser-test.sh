#!/usr/bin/env bash
# Browser test of the playground: headless Chromium opens the page served by the release
# binary (on a free loopback port, stopped by PID), with the form filled from the URL
# (/?expr=...&ts=1&method=pulse&run=1, so no WebDriver is needed), and the DOM it dumps
# must show
#   * for 5*exp(-1.3*s)/(s+3)^2, T = 1, pulse: the display string of the expected answer
#     of the lecture-notes case in tests/fixtures/public.jsonl (the fixture's expected
#     system, shown through /v1/analyze), the step information and margins tables, and
#     the four plots (inline SVG with their classes);
#   * for an invalid expression: the service's problem detail next to the input, with its
#     field pointer and column.
#   * one horizon: the step table's peaks are the step plot's (4/(s^2+1.2s+4), zoh), and a
#     response that rises without overshoot shows "—" as its peak, in the table and the plot;
#   * the response of G(z) to a chosen input (4/(s(s+2)), T = 0.1, zoh, a ramp of amplitude 2
#     from initial outputs, all from the URL): the response plot (output and input traces,
#     the input's formula in the legend, on the step plot's horizon) and the steady-state
#     table (type 1, Kp ∞, Kv 2, ramp error 1/Kv = 0.5, parabola error ∞, for G(s) and
#     G(z)); too many initial outputs: the service's problem next to that field;
#   * load to a complete page: chromedriver (WebDriver, driven from Python's standard
#     library) loads the playground LOADS times on loopback in real time; the median time
#     from navigation start to data-state="done" (every table and plot filled) must stay
#     below LOAD_BUDGET_MS (default 1000 ms; printed either way).
# Then it writes the README screenshots to docs/ (two of the playground, one per plot
# kind) and prints the size and render time of each plot kind.
#
# Usage: scripts/browser-test.sh            (PULSO_BIN=path/to/pulso, default the release build)
# Needs: chromium (installed with apt-get when missing), python3, curl.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
BIN=${PULSO_BIN:-${CARGO_TARGET_DIR:-$ROOT/target}/release/pulso}
DOCS=${PULSO_DOCS_DIR:-$ROOT/docs}
CASES=$ROOT/tests/fixtures/public.jsonl
EXPR='5*exp(-1.3*s)/(s+3)^2'
BAD_EXPR='5*exp(-1.3*s)/(s+3^2'
OS_EXPR='4/(s^2+1.2*s+4)'
LOADS=${LOADS:-5}
LOAD_BUDGET_MS=${LOAD_BUDGET_MS:-1000}

if [ ! -x "$BIN" ]; then
  echo "browser-test: no binary at $BIN (cargo build --release, or set PULSO_BIN)" >&2
  exit 1
fi
if ! command -v chromium >/dev/null 2>&1 || ! command -v chromedriver >/dev/null 2>&1; then
  echo "browser-test: installing chromium"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver >/dev/null
fi
mkdir -p "$DOCS"

TMP=$(mktemp -d)
SERVER_PID=
DRIVER_PID=
cleanup() {
  if [ -n "$DRIVER_PID" ]; then
    kill "$DRIVER_PID" 2>/dev/null || true
    wait "$DRIVER_PID" 2>/dev/null || true
  fi
  if [ -n "$SERVER_PID" ]; then
    kill "$SERVER_PID" 2>/dev/null || true
    wait "$SERVER_PID" 2>/dev/null || true
  fi
  rm -rf "$TMP"
}
trap cleanup EXIT

free_port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1]); s.close()'; }
HTTP_PORT=$(free_port)
GRPC_PORT=$(free_port)
BASE="http://127.0.0.1:$HTTP_PORT"
RUST_LOG=warn "$BIN" serve --http-addr "127.0.0.1:$HTTP_PORT" --grpc-addr "127.0.0.1:$GRPC_PORT" &
SERVER_PID=$!
for _ in $(seq 1 100); do
  if "$BIN" healthcheck --url "$BASE/healthz" >/dev/null 2>&1; then break; fi
  sleep 0.1
done
"$BIN" healthcheck --url "$BASE/healthz" >/dev/null

fail() { echo "browser-test: FAIL: $*" >&2; exit 1; }
urlencode() { python3 -c 'import sys, urllib.parse; print(urllib.parse.quote(sys.argv[1], safe=""))' "$1"; }

# the expected display string: the fixture's expected system, displayed by the service
EXPECTED=$(python3 - "$CASES" "$EXPR" "$BASE" <<'EOF'
import json, sys, urllib.request
cases, expr, base = sys.argv[1:4]
for line in open(cases):
    c = json.loads(line)
    r = c.get("request", {})
    if c.get("op") == "c2d" and r.get("system", {}).get("expr") == expr \
            and r.get("ts") == 1 and r.get("method") == "pulse":
        e = c["expect"]["system"]
        body = {"system": {k: e[k] for k in ("num", "den", "ts", "delay") if k in e}}
        req = urllib.request.Request(base + "/v1/analyze", data=json.dumps(body).encode(),
                                     headers={"Content-Type": "application/json"})
        print(json.load(urllib.request.urlopen(req, timeout=30))["system"]["display"])
        break
else:
    sys.exit("no fixture case for " + expr)
EOF
)
echo "browser-test: expected display (${CASES##*/}): $EXPECTED"

N=0
chrome() {
  N=$((N + 1))
  timeout 120 chromium --headless --no-sandbox --disable-gpu --hide-scrollbars \
    --no-first-run --no-default-browser-check --user-data-dir="$TMP/profile-$N" \
    --virtual-time-budget=10000 "$@" 2>>"$TMP/chromium.log"
}

GOOD="$BASE/?expr=$(urlencode "$EXPR")&ts=1&method=pulse&run=1"
BAD="$BASE/?expr=$(urlencode "$BAD_EXPR")&ts=1&method=pulse&run=1"

# 1. the answer and the plots
chrome --dump-dom "$GOOD" >"$TMP/good.html" || fail "chromium could not load $GOOD (see its log below)"$'\n'"$(tail -n 20 "$TMP/chromium.log")"
grep -q '<body data-state="done"' "$TMP/good.html" || fail "the page did not finish: $(grep -o '<body[^>]*>' "$TMP/good.html")"
grep -qF "<code id=\"display\">$EXPECTED</code>" "$TMP/good.html" \
  || fail "the DOM does not show the expected display string '$EXPECTED'; it shows: $(grep -o '<code id="display">[^<]*' "$TMP/good.html")"
for kind in step response bode pzmap nyquist; do
  grep -q "class=\"pulso-plot pulso-$kind\"" "$TMP/good.html" || fail "no $kind plot in the DOM"
done
for cls in settling-band rise-time gain-margin phase-crossover unit-circle critical-point; do
  grep -q "class=\"[^\"]*\\b$cls\\b" "$TMP/good.html" || fail "no element of class $cls in the plots"
done
grep -q '<th scope="row">rise time</th><td>[0-9.]* s</td><td>[0-9.]* s</td>' "$TMP/good.html" \
  || fail "the step information table is missing: $(grep -o '<table id="step-info">.\{0,300\}' "$TMP/good.html")"
grep -q '<th scope="row">gain margin</th><td>[0-9.]* dB</td>' "$TMP/good.html" || fail "the margins table is missing"
echo "browser-test: ok: the playground shows $EXPECTED, step information, margins and 5 plots"

# 1b. peaks: a monotone rise has none (table and plot); an overshoot's peaks are the same
# numbers in the table and in the plot (one horizon for both)
OS="$BASE/?expr=$(urlencode "$OS_EXPR")&ts=0.3&method=zoh&run=1"
chrome --dump-dom "$OS" >"$TMP/os.html" || fail "chromium could not load $OS"
grep -q '<body data-state="done"' "$TMP/os.html" || fail "the overshoot page did not finish"
python3 - "$TMP/good.html" "$TMP/os.html" <<'EOF' || fail "the peaks of the table and the plot (above)"
import html, re, sys
def cells(dom, label):
    m = re.search(r'<th scope="row">' + re.escape(label) + r'</th><td>([^<]*)</td><td>([^<]*)</td>', dom)
    if not m:
        sys.exit("no table row " + label)
    return [html.unescape(c) for c in m.groups()]
def step_svg(dom):
    m = re.search(r'<figure[^>]*id="fig-step".*?</figure>', dom, re.S)
    return m.group(0) if m else sys.exit("no step figure")
def footer_peaks(svg):
    return [html.unescape(r).strip() for r in re.findall(r'<text class="info"[^>]*>\s*([^<]*)</text>', svg)]
good, os_ = open(sys.argv[1]).read(), open(sys.argv[2]).read()
# monotone: "—" in both columns, no peak marker, "peak —" in both footer rows
if cells(good, "peak") != ["—", "—"] or cells(good, "peak time") != ["—", "—"]:
    sys.exit("a monotone rise shows a peak in the table: %s %s" % (cells(good, "peak"), cells(good, "peak time")))
svg = step_svg(good)
if re.search(r'class="peak\b', svg):
    sys.exit("a monotone rise has a peak marker in the plot")
rows = footer_peaks(svg)
if len(rows) != 2 or not all("peak —" in r for r in rows):
    sys.exit("the plot's values do not say 'peak —': %s" % rows)
# overshoot: the table's peaks are the plot's, for G(s) and G(z)
rows = footer_peaks(step_svg(os_))
peaks, times = cells(os_, "peak"), cells(os_, "peak time")
for i, row in enumerate(rows[:2]):
    m = re.search(r"peak ([-0-9.e]+) at ([-0-9.e]+) s", row)
    if not m:
        sys.exit("plot row %d has no peak: %s" % (i, row))
    p, t = float(m.group(1)), float(m.group(2))
    tp, tt = float(peaks[i]), float(times[i].split()[0])
    if abs(p - tp) > 1e-3 * abs(p) or abs(t - tt) > 1e-3 * max(abs(t), 1):
        sys.exit("column %d: table peak %s at %s, plot peak %s at %s s" % (i, peaks[i], times[i], p, t))
print("browser-test: ok: one horizon: table peaks %s at %s = the plot's (%s)" % (peaks, times, " | ".join(rows[:2])))
EOF

# 1d. the response to a chosen input and the steady-state table
RAMP_EXPR='4/(s*(s+2))'
RAMP="$BASE/?expr=$(urlencode "$RAMP_EXPR")&ts=0.1&method=zoh&input=ramp&amp=2&ic=$(urlencode "0.5,0.25")&run=1"
chrome --dump-dom "$RAMP" >"$TMP/ramp.html" || fail "chromium could not load $RAMP"
grep -q '<body data-state="done"' "$TMP/ramp.html" || fail "the ramp page did not finish"
python3 - "$TMP/ramp.html" <<'EOF' || fail "the response plot and the steady-state table (above)"
import html, re, sys
dom = open(sys.argv[1]).read()
def fig(kind):
    m = re.search(r'<figure[^>]*id="fig-' + kind + r'".*?</figure>', dom, re.S)
    return m.group(0) if m else sys.exit("no %s figure" % kind)
resp = fig("response")
if 'class="pulso-plot pulso-response"' not in resp:
    sys.exit("no response plot in its figure")
for cls in ("trace-0", "input", "samples-0", "input-samples"):
    if not re.search(r'class="[^"]*\b' + cls + r'\b', resp):
        sys.exit("the response plot has no element of class " + cls)
texts = html.unescape(" ".join(re.findall(r"<text[^>]*>([^<]*)</text>", resp)))
for want in ("u[k] = 2·kT (ramp)", "from y[−1], y[−2], … = 0.5, 0.25"):
    if want not in texts:
        sys.exit("the response plot does not say %r: %s" % (want, texts[:400]))
# one horizon: the step plot's (G(s)'s), on G(z)'s grid: its last instant floor(t_f/T)·T
horizon = lambda svg: re.search(r"for t from 0 to ([0-9.e+-]+) s", html.unescape(svg))
hr, hs = horizon(resp), horizon(fig("step"))
T = 0.1
if not (hr and hs and abs(float(hr.group(1)) - int(float(hs.group(1)) / T + 1e-9) * T) <= 1e-3 * T):
    sys.exit("the response plot's horizon %s is not the step plot's %s on the grid of T = %s" % (hr and hr.group(1), hs and hs.group(1), T))
m = re.search(r'<table id="steady-state">.*?</table>', dom, re.S)
if not m:
    sys.exit("no steady-state table")
rows = dict((html.unescape(a), [html.unescape(b), html.unescape(c)]) for a, b, c in
            re.findall(r'<th scope="row">([^<]*)</th><td>([^<]*)</td><td>([^<]*)</td>', m.group(0)))
want = {"type": ["1", "1"], "Kp": ["∞", "∞"], "Kv": ["2", "2"], "error to a step": ["0", "0"],
        "error to a ramp": ["0.5", "0.5"], "error to a parabola": ["∞", "∞"], "closed loop": ["stable", "stable"]}
for k, v in want.items():
    if rows.get(k) != v:
        sys.exit("steady-state row %r: %s, expected %s (table %s)" % (k, rows.get(k), v, rows))
print("browser-test: ok: response of G(z) to u[k] = 2·kT from y[-1], y[-2] = 0.5, 0.25 to %s s (the step plot's %s s); steady state %s"
      % (hr.group(1), hs.group(1), "; ".join("%s %s" % (k, "/".join(rows[k])) for k in want)))
EOF
BAD_IC="$BASE/?expr=$(urlencode "$RAMP_EXPR")&ts=0.1&method=zoh&input=step&ic=$(urlencode "1,2,3")&run=1"
chrome --dump-dom "$BAD_IC" >"$TMP/bad-ic.html" || fail "chromium could not load $BAD_IC"
python3 - "$TMP/bad-ic.html" <<'EOF' || fail "too many initial outputs (above)"
import re, sys, html
dom = open(sys.argv[1]).read()
m = re.search(r'<div id="ic-error"([^>]*)>(.*?)</div>', dom, re.S)
if not m or "hidden" in m.group(1):
    sys.exit("the error box next to the initial outputs is empty or hidden")
t = html.unescape(re.sub(r"<[^>]+>", " ", m.group(2)))
if "field /initial/output" not in t or "at most 2" not in t:
    sys.exit("the initial-outputs error box says: " + t)
print("browser-test: ok: 3 initial outputs for G(z) of order 2: " + " ".join(t.split())[:160])
EOF

# 1c. load to a complete page, in real time, through WebDriver (chromedriver on loopback)
DRIVER_PORT=$(free_port)
chromedriver --port="$DRIVER_PORT" >"$TMP/chromedriver.log" 2>&1 &
DRIVER_PID=$!
python3 - "$DRIVER_PORT" "$GOOD" "$LOADS" "$LOAD_BUDGET_MS" "$TMP/profile-wd" <<'EOF' || fail "load to complete (above)"
import json, statistics, sys, time, urllib.request
port, url, loads, budget, profile = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4]), sys.argv[5]
wd = "http://127.0.0.1:%s" % port
def call(method, path, body=None):
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(wd + path, data=data, method=method,
                                 headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=60) as r:
        return json.load(r)["value"]
for _ in range(100):
    try:
        call("GET", "/status")
        break
    except Exception:
        time.sleep(0.1)
caps = {"capabilities": {"alwaysMatch": {"browserName": "chrome", "goog:chromeOptions": {
    "binary": "/usr/bin/chromium",
    "args": ["--headless", "--no-sandbox", "--disable-gpu", "--user-data-dir=" + profile,
             "--window-size=1400,1880", "--no-first-run"]}}}}
sid = call("POST", "/session", caps)["sessionId"]
try:
    def js(script):
        return call("POST", "/session/%s/execute/sync" % sid, {"script": script, "args": []})
    times, ready = [], []
    for i in range(loads + 1):
        call("POST", "/session/%s/url" % sid, {"url": url})  # returns after the load event
        deadline = time.time() + 10
        while js("return document.body.dataset.state") not in ("done", "error"):
            if time.time() > deadline:
                sys.exit("the page did not complete within 10 s")
            time.sleep(0.005)
        state = js("return document.body.dataset.state")
        if state != "done":
            sys.exit("the page ended in state " + state)
        ms = float(js("return document.body.dataset.completeMs"))
        dom = js("return performance.getEntriesByType('navigation')[0].domContentLoadedEventEnd")
        if i > 0:  # the first load warms the browser (profile, cache of the page's files)
            times.append(ms)
            ready.append(dom)
    med = statistics.median(times)
    print("browser-test: load to complete page (%d loads, real time, loopback): median %.0f ms, min %.0f, max %.0f (skeleton shown at DOM ready, median %.0f ms)"
          % (len(times), med, min(times), max(times), statistics.median(ready)))
    if med >= budget:
        sys.exit("the playground took %.0f ms (median) from load to complete; the budget is %.0f ms" % (med, budget))
finally:
    call("DELETE", "/session/%s" % sid)
EOF
kill "$DRIVER_PID" 2>/dev/null || true
wait "$DRIVER_PID" 2>/dev/null || true
DRIVER_PID=

# 2. an invalid expression: the problem next to the input, with its column
chrome --dump-dom "$BAD" >"$TMP/bad.html" || fail "chromium could not load $BAD"
grep -q '<body data-state="error"' "$TMP/bad.html" || fail "the invalid expression did not end in the error state"
ERR=$(python3 - "$TMP/bad.html" <<'EOF'
import re, sys, html
dom = open(sys.argv[1]).read()
m = re.search(r'<div id="expr-error"([^>]*)>(.*?)</div>', dom, re.S)
if not m or "hidden" in m.group(1):
    sys.exit("the error box next to the expression is empty or hidden")
print(html.unescape(re.sub(r"<[^>]+>", " ", m.group(2))))
EOF
) || fail "$ERR"
for want in "field /system/expr" "column 21" "invalid_argument" "expected ')'"; do
  grep -qF "$want" <<<"$ERR" || fail "the error box lacks '$want': $ERR"
done
echo "browser-test: ok: the invalid expression shows: $(tr -s ' \n' ' ' <<<"$ERR" | cut -c1-160)"

# 3. screenshots for the README
chrome --window-size=1400,1880 --screenshot="$DOCS/playground.png" "$GOOD" >/dev/null
chrome --window-size=1400,560 --screenshot="$DOCS/playground-error.png" "$BAD" >/dev/null
for kind in step bode nyquist pzmap; do
  chrome --window-size=800,500 --screenshot="$DOCS/plot-$kind.png" "$GOOD&only=$kind" >/dev/null
done
chrome --window-size=800,500 --screenshot="$DOCS/plot-response.png" "$RAMP&only=response" >/dev/null
for f in playground playground-error plot-step plot-response plot-bode plot-nyquist plot-pzmap; do
  [ -s "$DOCS/$f.png" ] || fail "no screenshot $DOCS/$f.png"
done
echo "browser-test: screenshots: $(cd "$DOCS" && ls -1 playground*.png plot-*.png | tr '\n' ' ')"

# 4. what a plot costs (release build, through HTTP on loopback; best of 5)
echo "browser-test: plot sizes and times (800x500, G(s) = $EXPR with its pulse c2d, T = 1 s):"
body_of() {
  case $1 in
    pzmap) echo '{"system": {"expr": "z^(-1)*0.4286*(z+0.02134)/(z-0.04979)^2", "ts": 1}}' ;;
    response) echo '{"system": {"expr": "z^(-1)*0.4286*(z+0.02134)/(z-0.04979)^2", "ts": 1}, "input": {"kind": "ramp", "amplitude": 2}, "initial": {"output": [0.5, 0.25]}, "t_final": 12}' ;;
    *) echo "{\"system\": {\"expr\": \"$EXPR\"}, \"plot\": {\"c2d\": {\"ts\": 1, \"method\": \"pulse\"}}}" ;;
  esac
}
for kind in step response bode nyquist pzmap; do
  best=
  for _ in 1 2 3 4 5; do
    out=$(curl -s -o "$TMP/$kind.svg" -w '%{http_code} %{time_total}' -H 'Content-Type: application/json' \
      --data "$(body_of "$kind")" "$BASE/v1/plot/$kind")
    [ "${out%% *}" = 200 ] || fail "POST /v1/plot/$kind answered ${out%% *}"
    t=${out#* }
    best=$(python3 -c "import sys; a=float(sys.argv[1]); print(a if sys.argv[2]=='' else min(a, float(sys.argv[2])))" "$t" "$best")
  done
  printf '  %-8s %7d bytes  %6.1f ms\n' "$kind" "$(wc -c <"$TMP/$kind.svg")" "$(python3 -c "print(float('$best')*1e3)")"
done
echo "browser-test: passed"
