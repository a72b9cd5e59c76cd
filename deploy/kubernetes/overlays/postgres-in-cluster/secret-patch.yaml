apiVersion: v1
kind: Secret
metadata:
  name: pulso-secrets
stringData:
  # connect_timeout: a request that needs the job store fails (503) after 5 s when
  # PostgreSQL is unreachable instead of waiting for TCP's own timeout
  job-store-url: "postgres://pulso:change-me-too@pulso-postgres:5432/pulso?connect_timeout=5"
