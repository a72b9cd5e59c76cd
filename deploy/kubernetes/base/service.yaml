# One virtual IP for both doors. gRPC multiplexes calls on long-lived HTTP/2
# connections, which kube-proxy balances per connection, not per call: clients with
# many calls should open several channels (or balance over the headless service
# pulso-headless).
apiVersion: v1
kind: Service
metadata:
  name: pulso
  labels:
    app.kubernetes.io/name: pulso
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: pulso
    app.kubernetes.io/component: server
  ports:
    - name: http
      port: 8080
      targetPort: http
      protocol: TCP
      appProtocol: http
    - name: grpc
      port: 50051
      targetPort: grpc
      protocol: TCP
      appProtocol: kubernetes.io/h2c
---
# Every ready replica's address, for client-side gRPC balancing (dns:///pulso-headless:50051).
apiVersion: v1
kind: Service
metadata:
  name: pulso-headless
  labels:
    app.kubernetes.io/name: pulso
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: pulso
    app.kubernetes.io/component: server
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      protocol: TCP
      appProtocol: kubernetes.io/h2c
