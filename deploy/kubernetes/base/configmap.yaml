# Settings of every replica (each is a `PULSO_*` variable; `pulso serve --help` and the
# README's configuration table list them all). Secrets (API keys, the PostgreSQL URL
# with its password) are in the Secret `pulso-secrets`, not here.
apiVersion: v1
kind: ConfigMap
metadata:
  name: pulso-config
  labels:
    app.kubernetes.io/name: pulso
data:
  PULSO_HTTP_ADDR: "0.0.0.0:8080"
  PULSO_GRPC_ADDR: "0.0.0.0:50051"
  PULSO_LOG_FORMAT: "json"
  RUST_LOG: "info"
  # SIGTERM: readiness turns 503, in-flight work gets this long; keep it below
  # terminationGracePeriodSeconds minus the preStop pause (deployment.yaml).
  PULSO_DRAIN_SECONDS: "10"
  # Threads: 0 = one per core the process may use (the CPU limit is honoured).
  PULSO_COMPUTE_THREADS: "0"
  PULSO_MAX_CONCURRENCY: "256"
  PULSO_COMPUTE_TIMEOUT_MS: "10000"
  PULSO_MAX_BODY_BYTES: "8388608"
  # Per caller (API key, or client address without keys); 0 = no limit.
  PULSO_RATE_LIMIT_RPS: "0"
  PULSO_ITEM_RATE_LIMIT: "0"
  # Jobs (shared by all replicas through PostgreSQL).
  PULSO_JOB_WORKERS: "2"
  PULSO_JOB_CHUNK_ITEMS: "256"
  PULSO_JOB_LEASE_SECONDS: "15"
  PULSO_JOB_RETENTION_SECONDS: "86400"
  PULSO_MAX_JOB_ITEMS: "100000"
  PULSO_MAX_QUEUED_ITEMS: "1000000"
  PULSO_MAX_QUEUED_JOBS: "1000"
  # The keys file is the Secret's `api-keys`, mounted read-only (deployment.yaml).
  PULSO_API_KEYS_FILE: "/etc/pulso/keys/api-keys"
  # OTEL_EXPORTER_OTLP_ENDPOINT: "http://otel-collector.observability:4317"
