# The job store: PostgreSQL (the official image's conventions: POSTGRES_USER,
# POSTGRES_PASSWORD, POSTGRES_DB, PGDATA; UID 999). One instance: pulso's replicas
# share it, and while it is down only the job routes fail (503 with Retry-After).
apiVersion: v1
kind: Secret
metadata:
  name: pulso-postgres
  labels:
    app.kubernetes.io/name: pulso-postgres
type: Opaque
stringData:
  POSTGRES_USER: pulso
  POSTGRES_DB: pulso
  POSTGRES_PASSWORD: change-me-too
---
apiVersion: v1
kind: Service
metadata:
  name: pulso-postgres
  labels:
    app.kubernetes.io/name: pulso-postgres
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: pulso-postgres
  ports:
    - name: postgres
      port: 5432
      targetPort: postgres
      protocol: TCP
---
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: pulso-postgres
  labels:
    app.kubernetes.io/name: pulso-postgres
    app.kubernetes.io/component: job-store
spec:
  serviceName: pulso-postgres
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: pulso-postgres
  template:
    metadata:
      labels:
        app.kubernetes.io/name: pulso-postgres
        app.kubernetes.io/component: job-store
    spec:
      terminationGracePeriodSeconds: 60
      automountServiceAccountToken: false
      enableServiceLinks: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 999
        runAsGroup: 999
        fsGroup: 999
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: postgres
          image: postgres
          imagePullPolicy: IfNotPresent
          ports:
            - name: postgres
              containerPort: 5432
              protocol: TCP
          envFrom:
            - secretRef:
                name: pulso-postgres
          env:
            - name: PGDATA
              value: /var/lib/postgresql/data/pgdata
          resources:
            requests:
              cpu: 250m
              memory: 256Mi
            limits:
              memory: 1Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          readinessProbe:
            exec:
              command: ["sh", "-c", "pg_isready -U \"$POSTGRES_USER\" -d \"$POSTGRES_DB\" -h 127.0.0.1"]
            periodSeconds: 5
            timeoutSeconds: 3
          livenessProbe:
            exec:
              command: ["sh", "-c", "pg_isready -U \"$POSTGRES_USER\" -d \"$POSTGRES_DB\" -h 127.0.0.1"]
            initialDelaySeconds: 30
            periodSeconds: 10
            timeoutSeconds: 5
          volumeMounts:
            - name: data
              mountPath: /var/lib/postgresql/data
            # the server's socket directory and temporary files (root fs is read-only)
            - name: run
              mountPath: /var/run/postgresql
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: run
          emptyDir: {}
        - name: tmp
          emptyDir: {}
  volumeClaimTemplates:
    - metadata:
        name: data
      spec:
        accessModes: ["ReadWriteOnce"]
        resources:
          requests:
            storage: 10Gi
