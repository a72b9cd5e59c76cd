#!/usr/bin/env bash
# Kubernetes check: the manifests of deploy/kubernetes rendered by kustomize (`kubectl
# kustomize`), validated against the Kubernetes schemas, then run for real without a
# cluster by `podman kube play` (podman 4.3, runc), on loopback ports only:
#   - base and overlay render; every object validates (strict) against the Kubernetes
#     1.30 and newest schemas of `kubernetes-validate`; the Deployment follows the rules
#     of docs/DEPLOY.md (scripts/kube_check.py validate);
#   - an operator's overlay on top of postgres-in-cluster (images, a generated API key
#     and PostgreSQL password through secretGenerator) renders and validates too; what
#     podman can play is made from it (scripts/kube_check.py to-podman): the PostgreSQL
#     StatefulSet pod with its volume claim, and the Deployment's 2 replicas as pods;
#   - every fixture request through both replicas gives byte-identical answers;
#   - a 20 000-item job submitted through replica 0, SIGKILLed at about a third, is
#     finished by replica 1: nothing lost, nothing doubled, equal to the sync batch;
#   - a rolling restart (one replica at a time: out of the endpoints, preStop pause,
#     SIGTERM -> exit 0, a new pod, ready) loses no request of a steady client load.
#
# Usage: scripts/kube-check.sh [--bin PATH] [--image NAME] [--venv DIR]
#   --bin    release binary for the pulso image (env PULSO_BIN; default
#            target/release/pulso); not needed with --image
#   --image  an existing pulso image to use (env PULSO_IMAGE), e.g. the one
#            scripts/container-smoke.sh keeps with PULSO_SMOKE_KEEP_IMAGE=NAME
#   --venv   Python venv (env PULSO_CI_VENV; default target/ci-venv); PyYAML and
#            kubernetes-validate are pip-installed into it when missing
# Other settings (env): PULSO_KUBE_ITEMS (20000), PULSO_KUBE_LOAD_CLIENTS (4),
#   PULSO_KUBE_LOAD_RATE (25 requests/s per client).
#
# Installs podman, runc, kubectl and python3-venv with apt-get when missing (root). Uses
# its own containers.conf through CONTAINERS_CONF. Makes the base image with
# scripts/container-smoke.sh when it is missing, and the PostgreSQL stand-in image
# localhost/pulso-postgres:15 (deploy/podman/postgres) when missing; keeps both as
# caches and removes every pod, volume, network and other image it made.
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
    *) echo "kube-check: unknown argument $1" >&2; exit 2 ;;
  esac
done

BASE_IMAGE=docker.io/library/debian:bookworm-slim
PG_IMAGE=localhost/pulso-postgres:15
TAG=pulso-kube-$$
NET=$TAG
PODS=(pulso-0 pulso-1 pulso-postgres)
ITEMS=${PULSO_KUBE_ITEMS:-20000}
CLIENTS=${PULSO_KUBE_LOAD_CLIENTS:-4}
RATE=${PULSO_KUBE_LOAD_RATE:-25}
KUBE=$ROOT/deploy/kubernetes

say() { printf '[kube-check] %s\n' "$*"; }
die() { printf '[kube-check] FAIL: %s\n' "$*" >&2; exit 1; }
now_ms() { date +%s%3N; }
T0=$(now_ms)

WORK=$(mktemp -d /tmp/pulso-kube-check.XXXXXX)
CLEAN_PODMAN=0
BUILT_IMAGE=
cleanup() {
  local rc=$?
  set +e
  if [ "$CLEAN_PODMAN" = 1 ]; then
    for p in "${PODS[@]}"; do
      # (none of these names existed before this run: checked below)
      if podman pod exists "$p" 2>/dev/null; then
        if [ "$rc" != 0 ]; then
          for c in $(podman pod inspect --format '{{range .Containers}}{{.Name}} {{end}}' "$p"); do
            case $c in *-infra) continue ;; esac
            say "logs of $c:"; podman logs --tail 8 "$c" 2>&1 | cut -c1-240 | sed 's/^/    /'
          done
        fi
        podman pod rm -f "$p" >/dev/null 2>&1
      fi
    done
    podman volume rm -f "data-pulso-postgres-0-$TAG" >/dev/null 2>&1
    podman network rm -f "$NET" >/dev/null 2>&1
    [ -n "$BUILT_IMAGE" ] && podman rmi -f "$BUILT_IMAGE" >/dev/null 2>&1
  fi
  rm -rf "$WORK"
  if [ "$rc" = 0 ]; then say "PASS in $(( ($(now_ms) - T0) / 1000 )) s"; else say "FAILED (exit $rc)"; fi
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

# ---------------------------------------------------------------------------------------
say "tools"
missing=()
command -v podman >/dev/null || missing+=(podman)
command -v runc >/dev/null || [ -x /usr/sbin/runc ] || missing+=(runc)
command -v kubectl >/dev/null || missing+=(kubectl)
command -v strip >/dev/null || missing+=(binutils)
command -v curl >/dev/null || missing+=(curl)
if [ ! -x "$VENV/bin/python" ] && ! python3 -c 'import ensurepip' 2>/dev/null; then missing+=(python3-venv); fi
if [ ${#missing[@]} -gt 0 ]; then
  [ "$(id -u)" = 0 ] || die "missing ${missing[*]}; install them or run as root"
  say "apt-get install ${missing[*]}"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >"$WORK/apt.log" 2>&1 \
    || { tail -n 20 "$WORK/apt.log" >&2; die "apt-get install ${missing[*]} failed (kubectl: any package with 'kubectl kustomize', kustomize v5)"; }
fi
export PATH=$PATH:/usr/sbin:/sbin
say "$(podman --version); kubectl $(kubectl version --client 2>/dev/null | sed -n 's/^Kustomize Version: /with kustomize /p')"

if [ ! -x "$VENV/bin/python" ]; then python3 -m venv "$VENV"; fi
if ! "$VENV/bin/python" -c 'import yaml, kubernetes_validate' 2>/dev/null; then
  say "pip install pyyaml kubernetes-validate into $VENV"
  "$VENV/bin/pip" install --quiet --disable-pip-version-check pyyaml kubernetes-validate
fi
PY=$VENV/bin/python

# ---------------------------------------------------------------------------------------
say "render and validate deploy/kubernetes"
kubectl kustomize "$KUBE/base" >"$WORK/base.yaml"
kubectl kustomize "$KUBE/overlays/postgres-in-cluster" >"$WORK/postgres-in-cluster.yaml"
"$PY" scripts/kube_check.py validate "$WORK/base.yaml" "$WORK/postgres-in-cluster.yaml"

# ---------------------------------------------------------------------------------------
# shellcheck source=scripts/lib/podman-conf.sh
. "$ROOT/scripts/lib/podman-conf.sh"
podman_runc_conf "$WORK"
for p in "${PODS[@]}"; do
  podman pod exists "$p" && die "a pod named $p exists already (not made by this run); remove it first"
done
CLEAN_PODMAN=1

if ! podman image exists "$BASE_IMAGE"; then
  say "no $BASE_IMAGE: scripts/container-smoke.sh makes it (and keeps it)"
  PULSO_BIN=$BIN PULSO_CI_VENV=$VENV scripts/container-smoke.sh >"$WORK/smoke.log" 2>&1 \
    || { tail -n 30 "$WORK/smoke.log" >&2; die "container-smoke.sh failed"; }
fi
if [ -n "$IMAGE" ]; then
  podman image exists "$IMAGE" || die "no image $IMAGE"
  say "pulso image: $IMAGE (given)"
else
  [ -x "$BIN" ] || die "no release binary at $BIN (cargo build --release, or --image NAME)"
  IMAGE=localhost/$TAG:latest
  mkdir -p "$WORK/ctx"
  strip --strip-all -o "$WORK/ctx/pulso" "$BIN"
  t=$(now_ms)
  podman build --quiet --pull=never --format docker --layers=false --target runtime-host \
    --build-arg VERSION="$(sed -n 's/^version = "\(.*\)"$/\1/p' Cargo.toml | head -n 1)" \
    --build-arg REVISION="$(git rev-parse HEAD 2>/dev/null || echo unknown)" \
    -f Dockerfile -t "$IMAGE" "$WORK/ctx" >"$WORK/build.log" 2>&1 \
    || { cat "$WORK/build.log" >&2; die "podman build failed"; }
  BUILT_IMAGE=$IMAGE
  say "pulso image: $IMAGE built in $(( ($(now_ms) - t) / 1000 )) s from $BIN"
fi
if podman image exists "$PG_IMAGE"; then
  say "PostgreSQL image: $PG_IMAGE (kept from an earlier run)"
else
  t=$(now_ms)
  say "PostgreSQL image: build $PG_IMAGE (deploy/podman/postgres: Debian's PostgreSQL 15; about a minute)"
  podman build --quiet --pull=never --format docker -t "$PG_IMAGE" deploy/podman/postgres >"$WORK/pg-build.log" 2>&1 \
    || { tail -n 30 "$WORK/pg-build.log" >&2; die "building $PG_IMAGE failed"; }
  say "PostgreSQL image built in $(( ($(now_ms) - t) / 1000 )) s"
fi

# ---------------------------------------------------------------------------------------
# An operator's overlay: the images, a fresh API key, a random PostgreSQL password.
say "an operator's overlay on postgres-in-cluster: images, API key, password (secretGenerator)"
KEYOUT=$(podman run --rm --pull=never --no-healthcheck --network none "$IMAGE" new-key kube-check)
KEY=$(printf '%s\n' "$KEYOUT" | sed -n 's/^key .*: //p')
KEYLINE=$(printf '%s\n' "$KEYOUT" | sed -n 's/^keys-file line .*: //p')
if [ -z "$KEY" ] || [ -z "$KEYLINE" ]; then die "pulso new-key printed: $KEYOUT"; fi
PW=$("$PY" -c 'import secrets; print(secrets.token_hex(16))')
mkdir -p "$WORK/overlay"
printf '%s\n' "$KEYLINE" >"$WORK/overlay/api-keys"
rel=$("$PY" -c 'import os,sys; print(os.path.relpath(sys.argv[1], sys.argv[2]))' "$KUBE/overlays/postgres-in-cluster" "$WORK/overlay")
cat >"$WORK/overlay/kustomization.yaml" <<EOF
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - $rel
images:
  - name: pulso
    newName: ${IMAGE%:*}
    newTag: "${IMAGE##*:}"
  - name: postgres
    newName: ${PG_IMAGE%:*}
    newTag: "${PG_IMAGE##*:}"
generatorOptions:
  disableNameSuffixHash: true
secretGenerator:
  - name: pulso-secrets
    behavior: replace
    files:
      - api-keys
    literals:
      - job-store-url=postgres://pulso:$PW@pulso-postgres:5432/pulso?connect_timeout=5
  - name: pulso-postgres
    behavior: replace
    literals:
      - POSTGRES_USER=pulso
      - POSTGRES_DB=pulso
      - POSTGRES_PASSWORD=$PW
EOF
kubectl kustomize --load-restrictor LoadRestrictionsNone "$WORK/overlay" >"$WORK/check.yaml"
"$PY" scripts/kube_check.py validate "$WORK/check.yaml"
HTTP_PORT=$("$PY" -c '
import socket
for p in range(20000, 60000, 7):
    try:
        ss = [socket.socket() for _ in range(4)]
        for s, q in zip(ss, (p, p + 1, p + 2, p + 3)):
            s.bind(("127.0.0.1", q))
        print(p); break
    except OSError:
        pass
    finally:
        for s in ss: s.close()')
"$PY" scripts/kube_check.py to-podman "$WORK/check.yaml" "$WORK/podman" --http-port "$HTTP_PORT" --grpc-port $((HTTP_PORT + 2))
# the PVC's volume gets this run's name (podman volumes are global)
sed -i "s/data-pulso-postgres-0\$/data-pulso-postgres-0-$TAG/" "$WORK/podman/store.yaml"

# ---------------------------------------------------------------------------------------
podman network create "$NET" >/dev/null
say "podman kube play: PostgreSQL (StatefulSet pod + volume claim) on network $NET"
t=$(now_ms)
podman kube play --network "$NET" "$WORK/podman/store.yaml" >"$WORK/play-store.log" 2>&1 \
  || { cat "$WORK/play-store.log" >&2; die "kube play store.yaml"; }
until podman exec pulso-postgres-postgres pg_isready -q -h 127.0.0.1 2>/dev/null; do
  [ $(( $(now_ms) - t )) -lt 60000 ] || die "PostgreSQL not ready after 60 s"
  sleep 0.3
done
say "PostgreSQL ready in $(( ($(now_ms) - t) / 1000 )) s (volume $(podman volume ls --format '{{.Name}}' | grep -c "$TAG") made from the claim)"
for i in 0 1; do
  t=$(now_ms)
  podman kube play --network "$NET" "$WORK/podman/pulso-$i.yaml" >"$WORK/play-$i.log" 2>&1 \
    || { cat "$WORK/play-$i.log" >&2; die "kube play pulso-$i.yaml"; }
  port=$((HTTP_PORT + i))
  until curl -fsS -o /dev/null "http://127.0.0.1:$port/readyz" 2>/dev/null; do
    [ $(( $(now_ms) - t )) -lt 60000 ] || die "pulso-$i not ready after 60 s"
    sleep 0.2
  done
  c=pulso-$i-pulso
  uid=$(podman exec "$c" cat /proc/1/status | awk '/^Uid:/ { print $2 }')
  ro=$(podman inspect --format '{{.HostConfig.ReadonlyRootfs}}' "$c")
  say "pulso-$i ready in $(( ($(now_ms) - t) / 1000 )) s on 127.0.0.1:$port (PID 1 uid $uid, read-only root: $ro)"
  [ "$uid" != 0 ] || die "pulso-$i runs as root"
done

"$PY" scripts/kube_check.py run --plan "$WORK/podman/plan.json" --network "$NET" \
  --cases tests/fixtures/public.jsonl --key "$KEY" --items "$ITEMS" \
  --workers "$CLIENTS" --rate "$RATE" | tee "$WORK/run.log"
