# pulso (../../base) plus PostgreSQL in the cluster: a one-pod StatefulSet with a
# persistent volume, reached at pulso-postgres:5432. Change the password in BOTH
# secret-patch.yaml (pulso's URL) and postgres.yaml (the server's), or generate both
# (docs/DEPLOY.md shows a secretGenerator overlay that does).
#   kubectl apply -k deploy/kubernetes/overlays/postgres-in-cluster
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - ../../base
  - postgres.yaml
patches:
  - path: secret-patch.yaml
labels:
  - pairs:
      app.kubernetes.io/part-of: pulso
    includeSelectors: false
images:
  - name: postgres
    newName: postgres
    newTag: 16-bookworm
