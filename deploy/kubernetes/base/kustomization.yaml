# pulso on Kubernetes, with the job store in an external PostgreSQL (its URL in the
# Secret `pulso-secrets`, key `job-store-url`). The overlay ../overlays/postgres-in-cluster
# adds a PostgreSQL StatefulSet instead. See docs/DEPLOY.md.
#   kubectl kustomize deploy/kubernetes/base
#   kubectl apply -k deploy/kubernetes/overlays/postgres-in-cluster
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
labels:
  - pairs:
      app.kubernetes.io/part-of: pulso
    includeSelectors: false
resources:
  - configmap.yaml
  - secret.yaml
  - deployment.yaml
  - service.yaml
  - pdb.yaml
  - hpa.yaml
images:
  - name: pulso
    newName: pulso
    newTag: 0.1.0
