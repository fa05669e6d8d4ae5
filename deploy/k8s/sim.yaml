# The sim bridge: one replica, since it keeps its worlds in memory and a client must reach the
# same one for a whole run (Recreate: never two at once). A ClusterIP Service is right here:
# there is one pod to reach.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: sim
  namespace: taskspace
  labels:
    app.kubernetes.io/name: sim
    app.kubernetes.io/part-of: taskspace
spec:
  replicas: 1
  revisionHistoryLimit: 5
  selector:
    matchLabels:
      app.kubernetes.io/name: sim
  strategy:
    type: Recreate
  template:
    metadata:
      labels:
        app.kubernetes.io/name: sim
        app.kubernetes.io/part-of: taskspace
    spec:
      automountServiceAccountToken: false
      enableServiceLinks: false
      terminationGracePeriodSeconds: 15
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: sim
          image: taskspace:local
          imagePullPolicy: IfNotPresent
          args: ["taskspace-sim", "serve", "--listen", "0.0.0.0:50052", "--metrics-listen", "0.0.0.0:9465"]
          ports:
            - name: grpc
              containerPort: 50052
              protocol: TCP
            - name: metrics
              containerPort: 9465
              protocol: TCP
          readinessProbe:
            grpc:
              port: 50052
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 2
          livenessProbe:
            grpc:
              port: 50052
            initialDelaySeconds: 10
            periodSeconds: 10
            timeoutSeconds: 5
            failureThreshold: 3
          resources:
            requests:
              cpu: 100m
              memory: 64Mi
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
  name: sim
  namespace: taskspace
  labels:
    app.kubernetes.io/name: sim
    app.kubernetes.io/part-of: taskspace
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: sim
  ports:
    - name: grpc
      port: 50052
      targetPort: grpc
      protocol: TCP
      appProtocol: grpc
    - name: metrics
      port: 9465
      targetPort: metrics
      protocol: TCP
      appProtocol: http
