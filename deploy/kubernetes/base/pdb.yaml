# Voluntary disruptions (node drains, upgrades) leave at least one replica serving.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: pulso
  labels:
    app.kubernetes.io/name: pulso
spec:
  minAvailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: pulso
      app.kubernetes.io/component: server
