# The demo: the closed loop on scenarios/clean.json once, against the planner pods (balanced by
# the client over the headless Service's records) and the sim. Its two init containers wait
# until each service answers its grpc.health.v1 probe (a failed probe exits 1 and is retried,
# restartPolicy OnFailure). The root filesystem is read-only: the report goes to an emptyDir at
# /out (`kubectl logs job/demo` shows the summary; mount a PersistentVolumeClaim there instead
# to keep index.html and run.json after the pod is gone).
apiVersion: batch/v1
kind: Job
metadata:
  name: demo
  namespace: taskspace
  labels:
    app.kubernetes.io/name: demo
    app.kubernetes.io/part-of: taskspace
spec:
  backoffLimit: 4
  activeDeadlineSeconds: 1200
  ttlSecondsAfterFinished: 86400
  template:
    metadata:
      labels:
        app.kubernetes.io/name: demo
        app.kubernetes.io/part-of: taskspace
    spec:
      restartPolicy: OnFailure
      automountServiceAccountToken: false
      enableServiceLinks: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      initContainers:
        - name: wait-planner
          image: taskspace:local
          imagePullPolicy: IfNotPresent
          args: ["taskspace-planner", "probe", "--addr", "http://planner:50051"]
          resources:
            requests:
              cpu: 10m
              memory: 16Mi
            limits:
              cpu: 100m
              memory: 64Mi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            runAsNonRoot: true
            runAsUser: 10001
            capabilities:
              drop: ["ALL"]
            seccompProfile:
              type: RuntimeDefault
        - name: wait-sim
          image: taskspace:local
          imagePullPolicy: IfNotPresent
          args: ["taskspace-sim", "probe", "--addr", "http://sim:50052"]
          resources:
            requests:
              cpu: 10m
              memory: 16Mi
            limits:
              cpu: 100m
              memory: 64Mi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            runAsNonRoot: true
            runAsUser: 10001
            capabilities:
              drop: ["ALL"]
            seccompProfile:
              type: RuntimeDefault
      containers:
        - name: demo
          image: taskspace:local
          imagePullPolicy: IfNotPresent
          args: ["taskspace", "run", "scenarios/clean.json", "--planner", "dns:///planner:50051", "--sim", "http://sim:50052", "--report", "/out"]
          resources:
            requests:
              cpu: 250m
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
          volumeMounts:
            - name: out
              mountPath: /out
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: out
          emptyDir:
            sizeLimit: 64Mi
        - name: tmp
          emptyDir:
            sizeLimit: 16Mi
