# syntax=docker/dockerfile:1
#
# pulso: HTTP/JSON on 8080, gRPC on 50051, SQLite job store in the /data volume.
#
# Two ways to build the same runtime image (see docs/CONTAINER.md):
#
#   with an image registry (the default last stage, `runtime`: compiles in `builder`):
#     docker build -t pulso .
#
#   without one (a host-built release binary; `runtime-host`, context = a directory
#   holding the stripped binary as `pulso`):
#     podman build --pull=never --format docker --target runtime-host -f Dockerfile -t pulso CTX
#
# Both final stages are `runtime-base` plus one COPY of the binary (mode 0755, owned by
# root) to the same place: everything else (user, volume, ports, environment, healthcheck, labels)
# lives in `runtime-base`.

ARG RUST_VERSION=1.95
ARG DEBIAN_IMAGE=debian:bookworm-slim

# ---------------------------------------------------------------------------------------
# builder: dependencies first from a manifest-only layer (cached until Cargo.toml,
# Cargo.lock, build.rs or proto/ change), then the crate itself.
FROM rust:${RUST_VERSION}-slim-bookworm AS builder
WORKDIR /src
# a stripped binary, without touching the project's release profile
ENV CARGO_PROFILE_RELEASE_STRIP=symbols \
    CARGO_TERM_COLOR=never
COPY Cargo.toml Cargo.lock build.rs ./
COPY proto ./proto
# Stub targets so that the manifest (lib, bin, the two declared [[bench]]es) resolves:
# this layer compiles every dependency and the build script, none of pulso's code.
RUN mkdir -p src benches \
    && echo 'fn main() {}' > src/main.rs \
    && touch src/lib.rs \
    && echo 'fn main() {}' > benches/core.rs \
    && echo 'fn main() {}' > benches/grpc_load.rs \
    && cargo build --release --locked --bin pulso \
    && rm -rf src benches \
       target/release/pulso target/release/deps/pulso-* target/release/deps/libpulso-* \
       target/release/.fingerprint/pulso-*
COPY src ./src
COPY benches ./benches
RUN cargo build --release --locked --bin pulso \
    && install -D -m 0755 target/release/pulso /out/pulso

# ---------------------------------------------------------------------------------------
# runtime-base: everything but the binary.
FROM ${DEBIAN_IMAGE} AS runtime-base
ARG VERSION=0.1.0
ARG REVISION=unknown
ARG SOURCE=https://example.invalid/pulso
LABEL org.opencontainers.image.title="pulso" \
      org.opencontainers.image.description="Analysis of sampled-data control systems: c2d, loops, margins, step responses (HTTP/JSON and gRPC)" \
      org.opencontainers.image.source="${SOURCE}" \
      org.opencontainers.image.version="${VERSION}" \
      org.opencontainers.image.revision="${REVISION}" \
      org.opencontainers.image.licenses="MIT OR Apache-2.0"
# A fixed non-root UID/GID (10001) so that orchestrators can verify runAsNonRoot and
# bind-mounted data directories can be chowned to it; /data is created and owned before
# the VOLUME line (changes after it would be discarded).
RUN groupadd --gid 10001 pulso \
    && useradd --uid 10001 --gid 10001 --no-log-init --no-create-home \
       --home-dir /nonexistent --shell /usr/sbin/nologin pulso \
    && mkdir -p /data \
    && chown 10001:10001 /data \
    && chmod 0750 /data
ENV PULSO_HTTP_ADDR=0.0.0.0:8080 \
    PULSO_GRPC_ADDR=0.0.0.0:50051 \
    PULSO_DATA_DIR=/data
VOLUME /data
EXPOSE 8080 50051
USER 10001:10001
# `pulso healthcheck` GETs http://$PULSO_HTTP_ADDR/healthz (0.0.0.0 read as 127.0.0.1)
HEALTHCHECK --interval=5s --timeout=5s --start-period=5s --retries=3 \
    CMD ["pulso", "healthcheck", "--timeout", "3"]
# SIGTERM: stop accepting, drain in-flight work (PULSO_DRAIN_SECONDS, 10 s), exit 0.
STOPSIGNAL SIGTERM
ENTRYPOINT ["pulso"]
CMD ["serve"]

# ---------------------------------------------------------------------------------------
# runtime-host: the runtime with a release binary built outside (no registry needed).
FROM runtime-base AS runtime-host
ARG PULSO_BINARY=pulso
COPY ${PULSO_BINARY} /usr/local/bin/pulso

# ---------------------------------------------------------------------------------------
# grader-base: the runtime plus the grading entrypoint for Gradescope and PrairieLearn
# (docs/PLATFORMS.md). Both platforms start the grading command as root in a directory
# they own (/autograder, /grade: bind mounts owned by root on the host), so this image
# runs as root; pulso only reads the submission as data (no student code runs), and the
# `serve` image above stays non-root.
FROM runtime-base AS grader-base
# hadolint ignore=DL3002
USER 0:0
COPY deploy/grader/pulso-grade /usr/local/bin/pulso-grade
RUN chmod 0755 /usr/local/bin/pulso-grade \
    && mkdir -p /autograder/source /autograder/submission /autograder/results /grade \
    && ln -s /usr/local/bin/pulso-grade /autograder/run_autograder
# Gradescope runs /autograder/run_autograder in /autograder; PrairieLearn runs the
# question's `entrypoint` (e.g. "/usr/local/bin/pulso-grade prairielearn") or this one.
WORKDIR /autograder
HEALTHCHECK NONE
ENTRYPOINT ["/usr/local/bin/pulso-grade"]
CMD []

# ---------------------------------------------------------------------------------------
# grader-host: the grading image with a release binary built outside (what CI runs:
# scripts/grader-check.sh; the context holds `pulso` and deploy/grader/pulso-grade).
FROM grader-base AS grader-host
ARG PULSO_BINARY=pulso
COPY ${PULSO_BINARY} /usr/local/bin/pulso

# ---------------------------------------------------------------------------------------
# grader: the grading image with the binary compiled in `builder`.
FROM grader-base AS grader
COPY --from=builder /out/pulso /usr/local/bin/pulso

# ---------------------------------------------------------------------------------------
# runtime (default): the runtime with the binary compiled in `builder`.
FROM runtime-base AS runtime
COPY --from=builder /out/pulso /usr/local/bin/pulso
