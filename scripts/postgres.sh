#!/usr/bin/env bash
# A throwaway PostgreSQL cluster on a loopback port for the job-store tests.
#   scripts/postgres.sh start DIR PORT   -> initdb (if needed) + start; prints the URL
#   scripts/postgres.sh stop DIR
# Installs Debian's postgresql package when no server binaries are found. The server
# runs as the `postgres` user (initdb refuses root), listens on 127.0.0.1 only, trust
# authentication (loopback, throwaway data).
set -euo pipefail
cmd=${1:?start|stop}
dir=${2:?data dir}

find_bin() {
  local b
  for b in /usr/lib/postgresql/*/bin; do
    [ -x "$b/pg_ctl" ] && { echo "$b"; return 0; }
  done
  return 1
}

if ! BIN=$(find_bin); then
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq >/dev/null
  apt-get install -y -qq postgresql >/dev/null
  BIN=$(find_bin)
fi

as_pg() {
  if [ "$(id -u)" = 0 ]; then
    su postgres -s /bin/bash -c "$*"
  else
    bash -c "$*"
  fi
}

case "$cmd" in
  start)
    port=${3:?port}
    mkdir -p "$dir"
    [ "$(id -u)" = 0 ] && chown postgres "$dir"
    if [ ! -f "$dir/PG_VERSION" ]; then
      as_pg "$BIN/initdb -D '$dir' --auth=trust -U postgres -E UTF8 >/dev/null"
    fi
    as_pg "$BIN/pg_ctl -D '$dir' -l '$dir/server.log' -w -o \"-p $port -c listen_addresses=127.0.0.1 -k '$dir' -c fsync=off\" start >/dev/null"
    echo "postgres://postgres@127.0.0.1:$port/postgres"
    ;;
  stop)
    as_pg "$BIN/pg_ctl -D '$dir' -m fast stop >/dev/null" || true
    ;;
  *)
    echo "usage: $0 start DIR PORT | stop DIR" >&2
    exit 2
    ;;
esac
