# shellcheck shell=bash
# Shared by the scripts that run podman (container-smoke, grader-check, kube-check,
# compose-check; sourced, not run). crun (Debian's default) fails on these machines on
# rlimits and hybrid cgroups; runc with explicit ulimits works.

# podman_runc_conf DIR: writes DIR/containers.conf (runc, explicit nofile/nproc ulimits no
# higher than this shell's hard limit, file events) and points CONTAINERS_CONF at it, so
# the system's containers.conf is replaced for the calling script only.
podman_runc_conf() {
  local dir=$1 hard nofile=16384
  hard=$(ulimit -Hn)
  if [ "$hard" != unlimited ] && [ "$hard" -lt "$nofile" ]; then nofile=$hard; fi
  cat >"$dir/containers.conf" <<CONF
[containers]
default_ulimits = ["nofile=$nofile:$nofile", "nproc=4096:4096"]
[engine]
runtime = "runc"
events_logger = "file"
CONF
  export CONTAINERS_CONF=$dir/containers.conf
}
