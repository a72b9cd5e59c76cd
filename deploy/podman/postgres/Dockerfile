# A stand-in for the official `postgres` image where no image registry is reachable
# (the CI machines): Debian's PostgreSQL 15 on the local debian:bookworm-slim, with the
# official image's conventions that the manifests and deploy/compose.yaml use:
# POSTGRES_USER / POSTGRES_PASSWORD / POSTGRES_DB on first start, PGDATA, UID:GID
# 999:999, port 5432, pg_isready on the PATH. Not a production image: use the official
# one (`postgres:16-bookworm`) or a managed PostgreSQL.
#   podman build --pull=never --format docker -t localhost/pulso-postgres:15 deploy/podman/postgres
ARG DEBIAN_IMAGE=debian:bookworm-slim
FROM ${DEBIAN_IMAGE}
# hadolint ignore=DL3008
RUN groupadd -r -g 999 postgres \
    && useradd -r -u 999 -g 999 -d /var/lib/postgresql -s /bin/bash postgres \
    && apt-get update \
    && apt-get install -y --no-install-recommends postgresql-common \
    && sed -ri 's/#(create_main_cluster) .*$/\1 = false/' /etc/postgresql-common/createcluster.conf \
    && apt-get install -y --no-install-recommends postgresql-15 \
    && rm -rf /var/lib/apt/lists/* \
    && mkdir -p /var/run/postgresql /var/lib/postgresql/data \
    && chown -R 999:999 /var/run/postgresql /var/lib/postgresql \
    && chmod 3777 /var/run/postgresql
COPY --chmod=0755 entrypoint.sh /usr/local/bin/postgres-entrypoint
ENV PATH=/usr/lib/postgresql/15/bin:$PATH \
    PGDATA=/var/lib/postgresql/data
VOLUME /var/lib/postgresql/data
EXPOSE 5432
USER 999:999
# SIGINT: PostgreSQL's "fast" shutdown (roll back open transactions, then stop)
STOPSIGNAL SIGINT
ENTRYPOINT ["postgres-entrypoint"]
