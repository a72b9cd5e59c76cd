#!/usr/bin/env bash
# The grading image, run for real: builds the Dockerfile's `grader-host` target (the
# `grader-base` stage on runtime-base, with the host's release binary, as
# scripts/container-smoke.sh builds `runtime-host`) with podman + runc, then
# scripts/grader_check.py runs it as each platform runs it, with no network:
#   - Gradescope: /autograder/{source,submission,submission_metadata.json,results} mounted,
#     /autograder/run_autograder run (a right, a partly wrong and a garbage submission of
#     examples/course, plus a misconfigured assignment);
#   - PrairieLearn: a job directory at /grade (data/data.json with submitted_answers and
#     params, student/, tests/assignment.toml; no results/), entrypoint
#     `pulso-grade prairielearn` (right, partly wrong, garbage);
# and checks every results.json field by field: exit code 0, the exact member set, scores,
# test names, points, statuses and feedback; the same files from the host binary; the same
# points from `pulso assignment grade`.
#
# Usage: scripts/grader-check.sh [--bin PATH]
#   --bin   release binary to put in the image (env PULSO_BIN; default target/release/pulso,
#           built with `cargo build --release` when missing)
# Env: PULSO_DEBIAN_MIRROR (as in container-smoke.sh), PULSO_GRADER_KEEP_WORK=1 (keep the
# layouts and results under /tmp for a look).
#
# Installs podman, runc and debootstrap with apt-get when missing (root). Uses its own
# containers.conf through CONTAINERS_CONF. Makes the base image when missing and keeps it
# (scripts/lib/debian-base.sh); removes the image and containers it made.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD

BIN=${PULSO_BIN:-$ROOT/target/release/pulso}
while [ $# -gt 0 ]; do
  case $1 in
    --bin) BIN=$2; shift 2 ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    *) echo "grader-check: unknown argument $1" >&2; exit 2 ;;
  esac
done

BASE_IMAGE=docker.io/library/debian:bookworm-slim
TAG=pulso-grader-check-$$
IMAGE=localhost/$TAG:latest

say() { printf '[grader-check] %s\n' "$*"; }
die() { printf '[grader-check] FAIL: %s\n' "$*" >&2; exit 1; }
now_ms() { date +%s%3N; }

WORK=$(mktemp -d /tmp/pulso-grader-check.XXXXXX)
CLEAN_PODMAN=0
cleanup() {
  local rc=$?
  set +e
  if [ "$CLEAN_PODMAN" = 1 ]; then
    podman ps -a --filter "label=pulso-grader-check=$TAG" --format '{{.ID}}' \
      | while read -r c; do podman rm -f -t 0 "$c" >/dev/null 2>&1; done
    podman rmi -f "$IMAGE" >/dev/null 2>&1
  fi
  if [ -d "$WORK/rootfs" ]; then
    awk -v r="$WORK/rootfs" 'index($2, r) == 1 { print $2 }' /proc/mounts | sort -r \
      | while read -r m; do umount -l "$m"; done
  fi
  if [ "${PULSO_GRADER_KEEP_WORK:-0}" = 1 ]; then
    say "kept $WORK"
  else
    rm -rf --one-file-system "$WORK"
  fi
  if [ "$rc" = 0 ]; then say "PASS"; else say "FAILED (exit $rc)"; fi
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

say "tools"
missing=()
command -v podman >/dev/null || missing+=(podman)
command -v runc >/dev/null || [ -x /usr/sbin/runc ] || missing+=(runc)
command -v debootstrap >/dev/null || [ -x /usr/sbin/debootstrap ] || missing+=(debootstrap)
command -v strip >/dev/null || missing+=(binutils)
command -v python3 >/dev/null || missing+=(python3)
if [ ${#missing[@]} -gt 0 ]; then
  [ "$(id -u)" = 0 ] || die "missing ${missing[*]}; install them (apt-get install ${missing[*]}) or run as root"
  say "apt-get install ${missing[*]}"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >"$WORK/apt.log" 2>&1 \
    || { tail -n 20 "$WORK/apt.log" >&2; die "apt-get install ${missing[*]} failed"; }
fi
export PATH=$PATH:/usr/sbin:/sbin
python3 -c 'import tomllib' 2>/dev/null || die "python3 >= 3.11 is needed (tomllib)"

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

# shellcheck source=scripts/lib/debian-base.sh
. "$ROOT/scripts/lib/debian-base.sh"
ensure_base_image

say "build $IMAGE (--target grader-host, stripped host binary)"
mkdir -p "$WORK/ctx/deploy/grader"
strip --strip-all -o "$WORK/ctx/pulso" "$BIN"
cp deploy/grader/pulso-grade "$WORK/ctx/deploy/grader/pulso-grade"
VERSION=$(sed -n 's/^version = "\(.*\)"$/\1/p' Cargo.toml | head -n 1)
REVISION=$(git rev-parse HEAD 2>/dev/null || echo unknown)
t0=$(now_ms)
podman build --quiet --pull=never --format docker --layers=false --target grader-host \
  --build-arg VERSION="$VERSION" --build-arg REVISION="$REVISION" \
  -f "$ROOT/Dockerfile" -t "$IMAGE" "$WORK/ctx" >"$WORK/build.log" 2>&1 \
  || { cat "$WORK/build.log" >&2; die "podman build failed"; }
say "built in $(( ($(now_ms) - t0) / 1000 )) s: $(podman image inspect --format '{{.Size}}' "$IMAGE" | awk '{printf "%.1f MB", $1/1e6}')"

python3 scripts/grader_check.py --image "$IMAGE" --bin "$BIN" --course examples/course \
  --work "$WORK/runs" --label "pulso-grader-check=$TAG"
