# Replace both values before deploying (docs/DEPLOY.md, "What an operator sets"):
#   api-keys       the keys file, one `label:hex-sha256` line per key (`pulso new-key LABEL`
#                  prints one); every /v1 request and gRPC call then needs
#                  `Authorization: Bearer KEY`. Health, readiness, /metrics (unless
#                  PULSO_METRICS_KEY_LABEL is set) and gRPC health stay open.
#   job-store-url  postgres://USER:PASSWORD@HOST:5432/DB of the shared job store
#                  (percent-encode special characters of the password).
apiVersion: v1
kind: Secret
metadata:
  name: pulso-secrets
  labels:
    app.kubernetes.io/name: pulso
type: Opaque
stringData:
  api-keys: |
    # label:hex-sha256 per line; this placeholder key matches no real key
    change-me:0000000000000000000000000000000000000000000000000000000000000000
  job-store-url: "postgres://pulso:change-me@postgres.example.internal:5432/pulso"
