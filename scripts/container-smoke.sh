#!/usr/bin/env bash
# Container smoke test: builds the runtime image from the Dockerfile (`runtime-host`: the
# same runtime stage as the default `runtime`, with the host's release binary) and runs it
# for real with podman + runc, on loopback only:
#   - the image: non-root user, HEALTHCHECK, STOPSIGNAL, ports, volume, labels; size;
#   - a container with a named volume and published loopback ports becomes healthy
#     (its own HEALTHCHECK, run with `podman healthcheck run`: no systemd timers here);
#   - POST /v1/c2d over HTTP, pulso.v1.AnalysisService/C2d over gRPC, gRPC health;
#   - a small job submitted, finished, its results read;
#   - the process inside runs as a non-root user;
#   - SIGTERM (podman stop: the image's STOPSIGNAL) -> exit code 0 within the drain time;
#   - a new container on the same volume (read-only root, no capabilities) reads the job's
#     results back; SIGTERM again -> exit 0;
#   - `pulso batch` in the image with no network equals the host binary's output.
#
# Usage: scripts/container-smoke.sh [--bin PATH] [--venv DIR]
#   --bin   release binary to put in the image (env PULSO_BIN; default target/release/pulso,
#           built with `cargo build --release` when missing)
#   --venv  Python venv with grpcio + grpcio-tools (env PULSO_CI_VENV; default
#           target/ci-venv, created when it has no grpcio)
# Other settings (env): PULSO_DEBIAN_MIRROR (default: the bookworm mirror apt uses),
#   PULSO_SMOKE_MAX_IMAGE_MB (100), PULSO_SMOKE_HEALTH_TIMEOUT (60 s),
#   PULSO_SMOKE_DROP_BASE=1 (also remove the base image at the end),
#   PULSO_SMOKE_KEEP_IMAGE=NAME (also tag the image NAME and keep it, for later checks such
#   as scripts/kube-check.sh --image NAME; whoever sets it removes it).
#
# Installs podman, runc and debootstrap with apt-get when missing (root). Uses its own
# containers.conf through CONTAINERS_CONF (nothing under /etc is touched). Makes the base
# image docker.io/library/debian:bookworm-slim with debootstrap when it is missing and
# keeps it as a cache; removes every other image, container and volume it made.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD

BIN=${PULSO_BIN:-$ROOT/target/release/pulso}
VENV=${PULSO_CI_VENV:-$ROOT/target/ci-venv}
while [ $# -gt 0 ]; do
  case $1 in
    --bin) BIN=$2; shift 2 ;;
    --venv) VENV=$2; shift 2 ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    *) echo "container-smoke: unknown argument $1" >&2; exit 2 ;;
  esac
done

BASE_IMAGE=docker.io/library/debian:bookworm-slim
TAG=pulso-smoke-$$
IMAGE=localhost/$TAG:latest
VOLUME=$TAG-data
NAME_A=$TAG-a
NAME_B=$TAG-b
MAX_MB=${PULSO_SMOKE_MAX_IMAGE_MB:-100}
HEALTH_TIMEOUT=${PULSO_SMOKE_HEALTH_TIMEOUT:-60}
DRAIN_SECONDS=10 # the image's default PULSO_DRAIN_SECONDS
CASES=$ROOT/tests/fixtures/public.jsonl

say() { printf '[container-smoke] %s\n' "$*"; }
# podman without systemd (as here) logs an error for every healthcheck timer it cannot
# add or remove; the script runs the checks itself (wait_healthy), so those lines go.
pm() { podman "$@" 2> >(grep -v 'unable to get systemd connection' >&2); }
die() { printf '[container-smoke] FAIL: %s\n' "$*" >&2; exit 1; }
now_ms() { date +%s%3N; }

WORK=$(mktemp -d /tmp/pulso-container-smoke.XXXXXX)
CLEAN_PODMAN=0
cleanup() {
  local rc=$?
  set +e
  if [ "$CLEAN_PODMAN" = 1 ]; then
    for c in "$NAME_A" "$NAME_B" "$TAG-batch" "$TAG-early"; do
      if podman container exists "$c" 2>/dev/null; then
        [ "$rc" != 0 ] && { say "logs of $c:"; podman logs --tail 30 "$c" 2>&1 | sed 's/^/    /'; }
        podman rm -f -v -t 0 "$c" >/dev/null 2>&1
      fi
    done
    podman volume rm -f "$VOLUME" >/dev/null 2>&1
    podman rmi -f "$IMAGE" >/dev/null 2>&1
    if [ "${PULSO_SMOKE_DROP_BASE:-0}" = 1 ]; then podman rmi -f "$BASE_IMAGE" >/dev/null 2>&1; fi
  fi
  # an interrupted debootstrap can leave /proc, /sys (or a bind of /dev) mounted in its root
  if [ -d "$WORK/rootfs" ]; then
    awk -v r="$WORK/rootfs" 'index($2, r) == 1 { print $2 }' /proc/mounts | sort -r \
      | while read -r m; do umount -l "$m"; done
  fi
  rm -rf --one-file-system "$WORK"
  if [ "$rc" = 0 ]; then say "PASS"; else say "FAILED (exit $rc)"; fi
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

# ---------------------------------------------------------------------------------------
say "tools"
missing=()
command -v podman >/dev/null || missing+=(podman)
command -v runc >/dev/null || [ -x /usr/sbin/runc ] || missing+=(runc)
command -v debootstrap >/dev/null || [ -x /usr/sbin/debootstrap ] || missing+=(debootstrap)
command -v strip >/dev/null || missing+=(binutils)
if ! command -v python3 >/dev/null; then
  missing+=(python3 python3-venv)
elif [ ! -x "$VENV/bin/python" ] && ! python3 -c 'import ensurepip' 2>/dev/null; then
  missing+=(python3-venv)
fi
if [ ${#missing[@]} -gt 0 ]; then
  [ "$(id -u)" = 0 ] || die "missing ${missing[*]}; install them (apt-get install ${missing[*]}) or run as root"
  say "apt-get install ${missing[*]}"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >"$WORK/apt.log" 2>&1 \
    || { tail -n 20 "$WORK/apt.log" >&2; die "apt-get install ${missing[*]} failed"; }
fi
export PATH=$PATH:/usr/sbin:/sbin

# runc with explicit ulimits (crun fails on these machines): scripts/lib/podman-conf.sh
# shellcheck source=scripts/lib/podman-conf.sh
. "$ROOT/scripts/lib/podman-conf.sh"
podman_runc_conf "$WORK"
CLEAN_PODMAN=1
podman --version

if [ ! -x "$BIN" ]; then
  say "no release binary at $BIN: cargo build --release"
  cargo build --release
  BIN=$ROOT/target/release/pulso
fi
if [ ! -x "$VENV/bin/python" ] || ! "$VENV/bin/python" -c 'import grpc, grpc_tools' 2>/dev/null; then
  say "Python venv with grpcio at $VENV"
  [ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
  "$VENV/bin/pip" install --quiet --disable-pip-version-check grpcio grpcio-tools
fi
PY=$VENV/bin/python

# ---------------------------------------------------------------------------------------
# The base image (debootstrap when missing; scripts/lib/debian-base.sh).
# shellcheck source=scripts/lib/debian-base.sh
. "$ROOT/scripts/lib/debian-base.sh"
ensure_base_image

# ---------------------------------------------------------------------------------------
say "build $IMAGE (--target runtime-host, stripped host binary)"
mkdir -p "$WORK/ctx"
strip --strip-all -o "$WORK/ctx/pulso" "$BIN"
VERSION=$(sed -n 's/^version = "\(.*\)"$/\1/p' Cargo.toml | head -n 1)
REVISION=$(git rev-parse HEAD 2>/dev/null || echo unknown)
t0=$(now_ms)
podman build --quiet --pull=never --format docker --layers=false --target runtime-host \
  --build-arg VERSION="$VERSION" --build-arg REVISION="$REVISION" \
  -f "$ROOT/Dockerfile" -t "$IMAGE" "$WORK/ctx" >"$WORK/build.log" 2>&1 \
  || { cat "$WORK/build.log" >&2; die "podman build failed"; }
say "built in $(( ($(now_ms) - t0) / 1000 )) s"
if [ -n "${PULSO_SMOKE_KEEP_IMAGE:-}" ]; then
  podman tag "$IMAGE" "$PULSO_SMOKE_KEEP_IMAGE"
  say "also tagged $PULSO_SMOKE_KEEP_IMAGE (kept)"
fi

podman image inspect "$IMAGE" >"$WORK/image.json"
"$PY" - "$WORK/image.json" "$MAX_MB" "$VERSION" <<'EOF'
import json, sys
img = json.load(open(sys.argv[1]))[0]
max_mb, version = float(sys.argv[2]), sys.argv[3]
cfg = img.get("Config", {})
size_mb = img["Size"] / 1e6
hc = img.get("Healthcheck") or img.get("HealthCheck") or cfg.get("Healthcheck") or {}
labels = cfg.get("Labels") or img.get("Labels") or {}
errors = []
user = cfg.get("User", "")
if not user or user.split(":")[0] in ("0", "root"):
    errors.append(f"image user {user!r} is root")
if "pulso" not in " ".join(hc.get("Test") or []):
    errors.append(f"no HEALTHCHECK with pulso healthcheck: {hc}")
if cfg.get("StopSignal") not in ("SIGTERM", "15", "TERM"):
    errors.append(f"stop signal {cfg.get('StopSignal')!r}")
ports = sorted(cfg.get("ExposedPorts") or {})
if ports != ["50051/tcp", "8080/tcp"]:
    errors.append(f"exposed ports {ports}")
if "/data" not in (cfg.get("Volumes") or {}):
    errors.append(f"volumes {cfg.get('Volumes')}")
env = dict(e.split("=", 1) for e in cfg.get("Env") or [])
for k, v in (("PULSO_HTTP_ADDR", "0.0.0.0:8080"), ("PULSO_GRPC_ADDR", "0.0.0.0:50051"),
             ("PULSO_DATA_DIR", "/data")):
    if env.get(k) != v:
        errors.append(f"{k}={env.get(k)!r}")
for k in ("source", "version", "licenses"):
    if not labels.get(f"org.opencontainers.image.{k}"):
        errors.append(f"no org.opencontainers.image.{k} label")
if labels.get("org.opencontainers.image.version") != version:
    errors.append(f"version label {labels.get('org.opencontainers.image.version')!r}, Cargo.toml {version}")
print(f"[container-smoke] image: {size_mb:.1f} MB (limit {max_mb:g} MB), user {user}, "
      f"ports {' '.join(ports)}, volume /data, stop signal {cfg.get('StopSignal')}")
print(f"[container-smoke] healthcheck: {' '.join(hc.get('Test') or [])} "
      f"(interval {hc.get('Interval', 0) / 1e9:g} s, timeout {hc.get('Timeout', 0) / 1e9:g} s, "
      f"start period {hc.get('StartPeriod', 0) / 1e9:g} s, retries {hc.get('Retries')})")
print("[container-smoke] labels: " + ", ".join(f"{k.rsplit('.', 1)[1]}={v}" for k, v in sorted(labels.items())
                                         if k.startswith("org.opencontainers.image.")))
if size_mb > max_mb:
    errors.append(f"image is {size_mb:.1f} MB, over {max_mb:g} MB")
if errors:
    print("[container-smoke] FAIL: " + "; ".join(errors), file=sys.stderr)
    sys.exit(1)
EOF
say "layers: $(podman history --format '{{.Size}}' "$IMAGE" | grep -v '^0 *B' | paste -sd' ') (base + binary)"

# ---------------------------------------------------------------------------------------
free_port() { "$PY" -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1]); s.close()'; }

# wait_healthy NAME START_MS: runs the container's own HEALTHCHECK until it passes (podman
# starts no healthcheck timers without systemd), then reads the recorded health status.
wait_healthy() {
  local name=$1 start=$2 deadline state
  deadline=$(( $(now_ms) + HEALTH_TIMEOUT * 1000 ))
  while :; do
    state=$(podman inspect --format '{{.State.Status}}' "$name")
    [ "$state" = running ] || die "$name is $state before becoming healthy"
    if podman healthcheck run "$name" >/dev/null 2>&1; then break; fi
    [ "$(now_ms)" -lt "$deadline" ] || die "$name not healthy after $HEALTH_TIMEOUT s"
    sleep 0.1
  done
  HEALTHY_MS=$(( $(now_ms) - start ))
  local health
  health=$(podman inspect --format '{{.State.Health.Status}}' "$name" 2>/dev/null \
    || podman inspect --format '{{.State.Healthcheck.Status}}' "$name")
  [ "$health" = healthy ] || die "$name: health status '$health' after a passing check"
  say "$name healthy $HEALTHY_MS ms after podman run (health status: $health)"
}

# stop_clean NAME HOW: SIGTERM (podman stop: the image's STOPSIGNAL, SIGKILL only after
# DRAIN_SECONDS+10 s; or podman kill -s TERM), then exit code 0 within the drain time.
stop_clean() {
  local name=$1 how=$2 t0 ms code
  t0=$(now_ms)
  if [ "$how" = stop ]; then
    pm stop --time $((DRAIN_SECONDS + 10)) "$name" >/dev/null
  else
    pm kill --signal TERM "$name" >/dev/null
    timeout $((DRAIN_SECONDS + 10)) podman wait "$name" >/dev/null || die "$name still running $((DRAIN_SECONDS + 10)) s after SIGTERM"
  fi
  ms=$(( $(now_ms) - t0 ))
  code=$(podman inspect --format '{{.State.ExitCode}}' "$name")
  [ "$code" = 0 ] || die "$name exited $code after SIGTERM (expected 0)"
  [ "$ms" -le $((DRAIN_SECONDS * 1000)) ] || die "$name took $ms ms to exit, over the $DRAIN_SECONDS s drain"
  say "$name: SIGTERM ($how) -> exit code $code after $ms ms (drain limit ${DRAIN_SECONDS} s)"
}

check_nonroot() {
  local name=$1 uid comm hostpid hostuid
  uid=$(podman exec "$name" cat /proc/1/status | awk '/^Uid:/ { print $2 }')
  comm=$(podman exec "$name" cat /proc/1/comm)
  hostpid=$(podman inspect --format '{{.State.Pid}}' "$name")
  hostuid=$(awk '/^Uid:/ { print $2 "/" $3 "/" $4 "/" $5 }' "/proc/$hostpid/status")
  [ "$comm" = pulso ] || die "PID 1 in $name is '$comm', not pulso"
  if [ -z "$uid" ] || [ "$uid" = 0 ]; then die "pulso in $name runs as uid '$uid'"; fi
  case "/$hostuid/" in */0/*) die "pulso (host pid $hostpid) has a root uid: $hostuid" ;; esac
  say "$name: PID 1 is $comm, uid $uid ($(podman exec "$name" id -un 2>/dev/null || echo '?')); on the host pid $hostpid, real/effective/saved/fs uid $hostuid"
}

HTTP_PORT=$(free_port)
GRPC_PORT=$(free_port)
podman volume create "$VOLUME" >/dev/null

say "run $NAME_A: volume $VOLUME:/data, 127.0.0.1:$HTTP_PORT->8080 (HTTP), 127.0.0.1:$GRPC_PORT->50051 (gRPC)"
t_run=$(now_ms)
pm run -d --pull=never --name "$NAME_A" -v "$VOLUME:/data" \
  -p "127.0.0.1:$HTTP_PORT:8080" -p "127.0.0.1:$GRPC_PORT:50051" \
  -e RUST_LOG=info "$IMAGE" >/dev/null
wait_healthy "$NAME_A" "$t_run"
RUN_TO_HEALTHY_MS=$HEALTHY_MS

"$PY" scripts/container_probe.py doors --http "http://127.0.0.1:$HTTP_PORT" --grpc "127.0.0.1:$GRPC_PORT" --cases "$CASES"
"$PY" scripts/container_probe.py submit --http "http://127.0.0.1:$HTTP_PORT" --cases "$CASES" --state "$WORK/job.json"
check_nonroot "$NAME_A"
say "volume $VOLUME holds: $(find "$(podman volume inspect --format '{{.Mountpoint}}' "$VOLUME")" -mindepth 1 -printf '%f ')"
stop_clean "$NAME_A" stop
pm rm "$NAME_A" >/dev/null

# A new container (not a restart of the same one, whose own filesystem would keep the
# data too): the results can only come from the volume.
HTTP_PORT=$(free_port)
GRPC_PORT=$(free_port)
say "run $NAME_B on the same volume (read-only root, all capabilities dropped, no-new-privileges), 127.0.0.1:$HTTP_PORT->8080"
t_run=$(now_ms)
pm run -d --pull=never --name "$NAME_B" -v "$VOLUME:/data" --read-only --cap-drop=ALL \
  --security-opt no-new-privileges \
  -p "127.0.0.1:$HTTP_PORT:8080" -p "127.0.0.1:$GRPC_PORT:50051" "$IMAGE" >/dev/null
wait_healthy "$NAME_B" "$t_run"
"$PY" scripts/container_probe.py results --http "http://127.0.0.1:$HTTP_PORT" --state "$WORK/job.json"
check_nonroot "$NAME_B"
stop_clean "$NAME_B" kill
pm rm "$NAME_B" >/dev/null

# ---------------------------------------------------------------------------------------
say "pulso batch inside the image, --network none"
"$PY" - "$CASES" >"$WORK/in.ndjson" <<'EOF'
import json, sys
for line in open(sys.argv[1]):
    if line.strip():
        c = json.loads(line)
        print(json.dumps({"id": c["id"], "op": c["op"], "params": c["request"]}))
EOF
pm run --rm -i --pull=never --name "$TAG-batch" --network none "$IMAGE" batch <"$WORK/in.ndjson" >"$WORK/out.ndjson"
"$BIN" batch <"$WORK/in.ndjson" >"$WORK/host.ndjson"
n_in=$(wc -l <"$WORK/in.ndjson")
n_out=$(wc -l <"$WORK/out.ndjson")
[ "$n_out" = "$n_in" ] || die "batch: $n_out result lines for $n_in requests"
cmp -s "$WORK/out.ndjson" "$WORK/host.ndjson" || die "batch output in the container differs from the host binary's"
say "batch: $n_in requests -> $n_out results, identical to the host binary's output"

# SIGTERM while the server is still starting (PID 1 ignores a signal it has no handler
# for: pulso registers its handlers first thing, so this one is not lost either).
say "run $TAG-early and stop it at once (SIGTERM during start-up)"
pm run -d --pull=never --name "$TAG-early" "$IMAGE" >/dev/null
stop_clean "$TAG-early" stop
pm rm -v "$TAG-early" >/dev/null

SIZE_MB=$(podman image inspect --format '{{.Size}}' "$IMAGE" | awk '{printf "%.1f", $1/1e6}')
say "summary: image $SIZE_MB MB; podman run -> healthy in $RUN_TO_HEALTHY_MS ms"
