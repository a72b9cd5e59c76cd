# CPU is what pulso spends (computations, JSON); memory stays flat. Utilisation is of the
# 500m request (deployment.yaml).
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: pulso
  labels:
    app.kubernetes.io/name: pulso
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: pulso
  minReplicas: 2
  maxReplicas: 10
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
  behavior:
    scaleDown:
      stabilizationWindowSeconds: 300
