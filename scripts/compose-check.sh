#!/usr/bin/env bash
# Compose check: deploy/compose.yaml (pulso x2 + PostgreSQL on one host) run once with
# podman-compose, on loopback ports only: both replicas become ready, answer a fixture
# request identically, a job submitted through one is finished and read through the other
# (with the API key of a generated keys file), then `down` removes it all.
#
# Usage: scripts/compose-check.sh [--bin PATH] [--image NAME] [--venv DIR]
#   (as scripts/kube-check.sh: the pulso image is built from the release binary unless
#   --image names one; the PostgreSQL stand-in localhost/pulso-postgres:15 is built from
#   deploy/podman/postgres when missing and kept)
# Installs podman, podman-compose and runc with apt-get when missing (root). Needs the
# base image docker.io/library/debian:bookworm-slim (scripts/container-smoke.sh makes it).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD

BIN=${PULSO_BIN:-$ROOT/target/release/pulso}
IMAGE=${PULSO_IMAGE:-}
VENV=${PULSO_CI_VENV:-$ROOT/target/ci-venv}
while [ $# -gt 0 ]; do
  case $1 in
    --bin) BIN=$2; shift 2 ;;
    --image) IMAGE=$2; shift 2 ;;
    --venv) VENV=$2; shift 2 ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    *) echo "compose-check: unknown argument $1" >&2; exit 2 ;;
  esac
done

BASE_IMAGE=docker.io/library/debian:bookworm-slim
PG_IMAGE=localhost/pulso-postgres:15
PROJECT=pulso-compose-$$
say() { printf '[compose-check] %s\n' "$*"; }
die() { printf '[compose-check] FAIL: %s\n' "$*" >&2; exit 1; }
now_ms() { date +%s%3N; }
T0=$(now_ms)

WORK=$(mktemp -d /tmp/pulso-compose-check.XXXXXX)
UP=0
BUILT_IMAGE=
compose() { podman-compose -f "$ROOT/deploy/compose.yaml" -p "$PROJECT" "$@"; }
# `down -v` of podman-compose 1.0.3 leaves the containers' anonymous volumes (the image's
# VOLUME /data) and the project network: those go too.
down_all() {
  local anon c
  anon=$(for c in $(podman ps -a --format '{{.Names}}' | grep "^${PROJECT}_"); do
    podman inspect --format '{{range .Mounts}}{{if eq .Type "volume"}}{{.Name}} {{end}}{{end}}' "$c"
  done)
  compose down -v >"$WORK/down.log" 2>&1 || return 1
  for v in $anon "${PROJECT}_pgdata"; do podman volume rm -f "$v" >/dev/null 2>&1; done
  podman network rm -f "${PROJECT}_default" >/dev/null 2>&1
  return 0
}
cleanup() {
  local rc=$?
  set +e
  if [ "$UP" = 1 ]; then
    if [ "$rc" != 0 ]; then
      for s in pulso-a pulso-b postgres; do
        say "logs of ${PROJECT}_${s}_1:"; podman logs --tail 8 "${PROJECT}_${s}_1" 2>&1 | cut -c1-240 | sed 's/^/    /'
      done
    fi
    down_all
  fi
  [ -n "$BUILT_IMAGE" ] && podman rmi -f "$BUILT_IMAGE" >/dev/null 2>&1
  rm -rf "$WORK"
  if [ "$rc" = 0 ]; then say "PASS in $(( ($(now_ms) - T0) / 1000 )) s"; else say "FAILED (exit $rc)"; fi
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

missing=()
command -v podman >/dev/null || missing+=(podman)
command -v podman-compose >/dev/null || missing+=(podman-compose)
command -v runc >/dev/null || [ -x /usr/sbin/runc ] || missing+=(runc)
command -v strip >/dev/null || missing+=(binutils)
command -v curl >/dev/null || missing+=(curl)
if [ ${#missing[@]} -gt 0 ]; then
  [ "$(id -u)" = 0 ] || die "missing ${missing[*]}; install them or run as root"
  say "apt-get install ${missing[*]}"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >"$WORK/apt.log" 2>&1 \
    || { tail -n 20 "$WORK/apt.log" >&2; die "apt-get install ${missing[*]} failed"; }
fi
export PATH=$PATH:/usr/sbin:/sbin
# shellcheck source=scripts/lib/podman-conf.sh
. "$ROOT/scripts/lib/podman-conf.sh"
podman_runc_conf "$WORK"
say "$(podman --version); $(podman-compose version 2>/dev/null | grep -i 'podman-compose' | head -n 1)"
PY=python3
[ -x "$VENV/bin/python" ] && PY=$VENV/bin/python

podman image exists "$BASE_IMAGE" || die "no $BASE_IMAGE (scripts/container-smoke.sh makes it)"
if [ -n "$IMAGE" ]; then
  podman image exists "$IMAGE" || die "no image $IMAGE"
else
  [ -x "$BIN" ] || die "no release binary at $BIN (cargo build --release, or --image NAME)"
  IMAGE=localhost/$PROJECT:latest
  mkdir -p "$WORK/ctx"
  strip --strip-all -o "$WORK/ctx/pulso" "$BIN"
  podman build --quiet --pull=never --format docker --layers=false --target runtime-host \
    -f Dockerfile -t "$IMAGE" "$WORK/ctx" >"$WORK/build.log" 2>&1 \
    || { cat "$WORK/build.log" >&2; die "podman build failed"; }
  BUILT_IMAGE=$IMAGE
fi
if ! podman image exists "$PG_IMAGE"; then
  say "build $PG_IMAGE (deploy/podman/postgres)"
  podman build --quiet --pull=never --format docker -t "$PG_IMAGE" deploy/podman/postgres >"$WORK/pg-build.log" 2>&1 \
    || { tail -n 30 "$WORK/pg-build.log" >&2; die "building $PG_IMAGE failed"; }
fi
say "images: $IMAGE, $PG_IMAGE"

KEYOUT=$(podman run --rm --pull=never --no-healthcheck --network none "$IMAGE" new-key compose-check)
KEY=$(printf '%s\n' "$KEYOUT" | sed -n 's/^key .*: //p')
printf '%s\n' "$KEYOUT" | sed -n 's/^keys-file line .*: //p' >"$WORK/keys.txt"
chmod 0644 "$WORK/keys.txt"
chmod 0755 "$WORK"
PORTS=$("$PY" -c '
import socket
out = []
for _ in range(4):
    s = socket.socket(); s.bind(("127.0.0.1", 0)); out.append(s)
print(" ".join(str(s.getsockname()[1]) for s in out))
for s in out: s.close()')
read -r A_HTTP A_GRPC B_HTTP B_GRPC <<<"$PORTS"
PULSO_POSTGRES_PASSWORD=$("$PY" -c 'import secrets; print(secrets.token_hex(16))')
export PULSO_IMAGE=$IMAGE PULSO_POSTGRES_IMAGE=$PG_IMAGE PULSO_KEYS_FILE=$WORK/keys.txt PULSO_POSTGRES_PASSWORD \
  PULSO_A_HTTP_PORT=$A_HTTP PULSO_A_GRPC_PORT=$A_GRPC PULSO_B_HTTP_PORT=$B_HTTP PULSO_B_GRPC_PORT=$B_GRPC

say "podman-compose -f deploy/compose.yaml -p $PROJECT up -d"
UP=1
t=$(now_ms)
compose up -d >"$WORK/up.log" 2>&1 || { tail -n 30 "$WORK/up.log" >&2; die "podman-compose up failed"; }
for port in "$A_HTTP" "$B_HTTP"; do
  until curl -fsS -o /dev/null "http://127.0.0.1:$port/readyz" 2>/dev/null; do
    [ $(( $(now_ms) - t )) -lt 90000 ] || die "127.0.0.1:$port not ready after 90 s"
    sleep 0.3
  done
done
say "both replicas ready $(( ($(now_ms) - t) / 1000 )) s after up: 127.0.0.1:$A_HTTP (pulso-a), 127.0.0.1:$B_HTTP (pulso-b)"

"$PY" - "http://127.0.0.1:$A_HTTP" "http://127.0.0.1:$B_HTTP" "$KEY" tests/fixtures/public.jsonl <<'EOF'
import json, sys, time, urllib.request, urllib.error
a, b, key, cases = sys.argv[1:5]
def call(method, url, body=None, auth=True):
    h = {"Content-Type": "application/json"}
    if auth:
        h["Authorization"] = f"Bearer {key}"
    req = urllib.request.Request(url, method=method, headers=h,
                                 data=None if body is None else json.dumps(body).encode())
    try:
        with urllib.request.urlopen(req, timeout=30) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.read()
def fail(m):
    print(f"[compose-check] FAIL: {m}", file=sys.stderr); sys.exit(1)
fixture = [json.loads(l) for l in open(cases) if l.strip()]
c2d = [c for c in fixture if c["op"] == "c2d"]
s, _ = call("POST", a + "/v1/c2d", c2d[0]["request"], auth=False)
if s != 401:
    fail(f"without a key: {s}, expected 401")
same = 0
for c in c2d:
    sa, ra = call("POST", a + "/v1/c2d", c["request"])
    sb, rb = call("POST", b + "/v1/c2d", c["request"])
    if sa != 200 or (sa, ra) != (sb, rb):
        fail(f"{c['id']}: {sa} vs {sb}")
    same += 1
items = [{"id": i, "op": "c2d", "params": c2d[i % len(c2d)]["request"]} for i in range(2000)]
s, raw = call("POST", a + "/v1/jobs", {"requests": items})
if s != 202:
    fail(f"POST /v1/jobs through pulso-a: {s} {raw[:200]}")
jid = json.loads(raw)["id"]
t = time.monotonic()
while True:
    s, raw = call("GET", f"{b}/v1/jobs/{jid}")
    v = json.loads(raw)
    if v["status"] == "succeeded":
        break
    if time.monotonic() - t > 60:
        fail(f"job not done: {v}")
    time.sleep(0.1)
s, raw = call("GET", f"{b}/v1/jobs/{jid}/results?offset=0&limit=5000")
res = json.loads(raw)["results"]
s, raw = call("POST", a + "/v1/batch", {"requests": items})
sync = json.loads(raw)["results"]
if [r["id"] for r in res] != list(range(2000)) or res != sync:
    fail("the job's results (read through pulso-b) differ from the sync batch (pulso-a)")
print(f"[compose-check] {same} c2d fixture requests identical through pulso-a and pulso-b (401 without the key); "
      f"a 2000-item job submitted to pulso-a, read from pulso-b: 2000 results, equal to the synchronous batch")
EOF
t=$(now_ms)
down_all || { tail -n 30 "$WORK/down.log" >&2; die "podman-compose down failed"; }
UP=0
left=$(podman ps -a --format '{{.Names}}' | grep -c "^${PROJECT}_" || true)
[ "$left" = 0 ] || die "$left containers of $PROJECT left after down"
podman volume exists "${PROJECT}_pgdata" && die "volume ${PROJECT}_pgdata left after down"
say "podman-compose down -v in $(( ($(now_ms) - t) / 1000 )) s: nothing of $PROJECT left"
