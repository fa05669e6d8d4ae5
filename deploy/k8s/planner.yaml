# The planner: a stateless Deployment of three replicas (scaled by planner-hpa.yaml), behind a
# headless Service. Headless (clusterIP: None): `planner` resolves to every ready pod's IP, so
# the client (`--planner dns:///planner:50051`) re-resolves and balances per request itself; a
# ClusterIP would pin each HTTP/2 connection, and so all of a client's requests, to one pod.
# Probes: the kubelet's own gRPC probe (grpc.health.v1, the empty service name "", which the
# planner reports SERVING while it serves). The image's user is uid/gid 10001.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: planner
  namespace: taskspace
  labels:
    app.kubernetes.io/name: planner
    app.kubernetes.io/part-of: taskspace
spec:
  replicas: 3
  revisionHistoryLimit: 5
  selector:
    matchLabels:
      app.kubernetes.io/name: planner
  # One pod at a time, the new one ready before an old one goes (swarm's start-first).
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxSurge: 1
      maxUnavailable: 0
  template:
    metadata:
      labels:
        app.kubernetes.io/name: planner
        app.kubernetes.io/part-of: taskspace
    spec:
      automountServiceAccountToken: false
      enableServiceLinks: false
      # The planner drains its streams on SIGTERM (each ends with its best plan).
      terminationGracePeriodSeconds: 30
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      topologySpreadConstraints:
        - maxSkew: 1
          topologyKey: kubernetes.io/hostname
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              app.kubernetes.io/name: planner
      containers:
        - name: planner
          image: taskspace:local
          imagePullPolicy: IfNotPresent
          # The image's ENTRYPOINT (docker/entrypoint.sh) execs these as the image's user.
          # --max-jobs: by default a pod admits twice its cores (its 1-CPU limit: 2) and refuses
          # more with RESOURCE_EXHAUSTED; plans are anytime and end by their deadline, so more
          # at once share the CPU (a smaller search each, not a later answer), and the HPA adds
          # pods when they keep it busy.
          args: ["taskspace-planner", "--listen", "0.0.0.0:50051", "--metrics-listen", "0.0.0.0:9464", "--max-jobs", "32"]
          ports:
            - name: grpc
              containerPort: 50051
              protocol: TCP
            - name: metrics
              containerPort: 9464
              protocol: TCP
          readinessProbe:
            grpc:
              port: 50051
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 2
          livenessProbe:
            grpc:
              port: 50051
            initialDelaySeconds: 10
            periodSeconds: 10
            timeoutSeconds: 5
            failureThreshold: 3
          # Not ready (out of the headless Service's DNS) before SIGTERM: clients, which
          # re-resolve every few seconds, stop sending new plans here first.
          lifecycle:
            preStop:
              sleep:
                seconds: 5
          resources:
            requests:
              cpu: 250m
              memory: 128Mi
            limits:
              cpu: "1"
              memory: 512Mi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            runAsNonRoot: true
            runAsUser: 10001
            capabilities:
              drop: ["ALL"]
            seccompProfile:
              type: RuntimeDefault
---
apiVersion: v1
kind: Service
metadata:
  name: planner
  namespace: taskspace
  labels:
    app.kubernetes.io/name: planner
    app.kubernetes.io/part-of: taskspace
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: planner
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      protocol: TCP
      appProtocol: grpc
    - name: metrics
      port: 9464
      targetPort: metrics
      protocol: TCP
      appProtocol: http
