# pulso x2 + PostgreSQL on one host (docs/DEPLOY.md, "One host: compose").
#
#   pulso new-key me | tail -n 1 | sed 's/^.*: //' > keys.txt   # the keys file (chmod 644)
#   export PULSO_POSTGRES_PASSWORD=$(openssl rand -hex 16) PULSO_KEYS_FILE=$PWD/keys.txt
#   podman-compose -f deploy/compose.yaml -p pulso up -d       # or: docker compose ...
#
# Both replicas share the job store (a job submitted to one is read and worked by both);
# put a proxy in front of 127.0.0.1:8080 and :8081 (or let clients pick either). Every
# setting is a PULSO_* variable (README, Configuration); the images are variables too
# (PULSO_IMAGE, PULSO_POSTGRES_IMAGE) for hosts without an image registry.
x-pulso: &pulso
  image: ${PULSO_IMAGE:-pulso:0.1.0}
  restart: unless-stopped
  read_only: true
  cap_drop: [ALL]
  security_opt: ["no-new-privileges:true"]
  # SIGTERM, then the drain (PULSO_DRAIN_SECONDS, 10 s) before the runtime kills
  stop_grace_period: 15s
  depends_on: [postgres]
  volumes:
    - ${PULSO_KEYS_FILE:?set PULSO_KEYS_FILE to the API keys file}:/run/secrets/pulso-keys:ro
  environment: &pulso-env
    PULSO_JOB_STORE: postgres://pulso:${PULSO_POSTGRES_PASSWORD:?set PULSO_POSTGRES_PASSWORD}@postgres:5432/pulso?connect_timeout=5
    PULSO_API_KEYS_FILE: /run/secrets/pulso-keys
    PULSO_LOG_FORMAT: json
    PULSO_JOB_RETENTION_SECONDS: "86400"
    RUST_LOG: info

services:
  postgres:
    image: ${PULSO_POSTGRES_IMAGE:-docker.io/library/postgres:16-bookworm}
    restart: unless-stopped
    environment:
      POSTGRES_USER: pulso
      POSTGRES_DB: pulso
      POSTGRES_PASSWORD: ${PULSO_POSTGRES_PASSWORD:?set PULSO_POSTGRES_PASSWORD}
      PGDATA: /var/lib/postgresql/data/pgdata
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -h 127.0.0.1 -U pulso -d pulso"]
      interval: 5s
      timeout: 3s
      retries: 5
    stop_grace_period: 30s

  pulso-a:
    <<: *pulso
    ports:
      - "127.0.0.1:${PULSO_A_HTTP_PORT:-8080}:8080"
      - "127.0.0.1:${PULSO_A_GRPC_PORT:-50051}:50051"

  pulso-b:
    <<: *pulso
    ports:
      - "127.0.0.1:${PULSO_B_HTTP_PORT:-8081}:8080"
      - "127.0.0.1:${PULSO_B_GRPC_PORT:-50052}:50051"

volumes:
  pgdata: {}
