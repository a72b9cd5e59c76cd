# Stateless replicas: any replica answers any request; async jobs live in PostgreSQL,
# whose chunk leases (SELECT ... FOR UPDATE SKIP LOCKED) let every replica's workers
# share a job and take over the chunks of a replica that died.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: pulso
  labels:
    app.kubernetes.io/name: pulso
    app.kubernetes.io/component: server
spec:
  replicas: 2
  revisionHistoryLimit: 5
  selector:
    matchLabels:
      app.kubernetes.io/name: pulso
      app.kubernetes.io/component: server
  strategy:
    type: RollingUpdate
    rollingUpdate:
      # one new replica ready before an old one goes: capacity never drops
      maxSurge: 1
      maxUnavailable: 0
  template:
    metadata:
      labels:
        app.kubernetes.io/name: pulso
        app.kubernetes.io/component: server
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "8080"
        prometheus.io/path: "/metrics"
    spec:
      # preStop pause (5 s) + drain (PULSO_DRAIN_SECONDS, 10 s) + margin
      terminationGracePeriodSeconds: 30
      automountServiceAccountToken: false
      enableServiceLinks: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      topologySpreadConstraints:
        - maxSkew: 1
          topologyKey: kubernetes.io/hostname
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              app.kubernetes.io/name: pulso
              app.kubernetes.io/component: server
      containers:
        - name: pulso
          image: pulso
          imagePullPolicy: IfNotPresent
          args: ["serve"]
          ports:
            - name: http
              containerPort: 8080
              protocol: TCP
            - name: grpc
              containerPort: 50051
              protocol: TCP
          envFrom:
            - configMapRef:
                name: pulso-config
          env:
            - name: PULSO_JOB_STORE
              valueFrom:
                secretKeyRef:
                  name: pulso-secrets
                  key: job-store-url
          resources:
            requests:
              cpu: 500m
              memory: 256Mi
            limits:
              cpu: "2"
              memory: 1Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          # gRPC health (grpc.health.v1.Health, open without a key) while starting
          startupProbe:
            grpc:
              port: 50051
            periodSeconds: 1
            failureThreshold: 30
          livenessProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          # /readyz turns 503 at SIGTERM (draining); it does not depend on PostgreSQL,
          # so the synchronous routes keep serving while the job store is down
          readinessProbe:
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 2
            timeoutSeconds: 2
            failureThreshold: 1
          lifecycle:
            # let the endpoints controller and kube-proxy drop this pod before SIGTERM
            preStop:
              exec:
                command: ["sleep", "5"]
          volumeMounts:
            - name: api-keys
              mountPath: /etc/pulso/keys
              readOnly: true
            # the image's VOLUME (SQLite store, unused with PostgreSQL)
            - name: data
              mountPath: /data
      volumes:
        - name: api-keys
          secret:
            secretName: pulso-secrets
            items:
              - key: api-keys
                path: api-keys
            defaultMode: 0440
        - name: data
          emptyDir:
            sizeLimit: 64Mi
