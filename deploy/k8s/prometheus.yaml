# Prometheus in the namespace, discovering the pods itself (kubernetes_sd_configs, role pod):
# the ConfigMap's prometheus.yml is deploy/prometheus/k8s.yml verbatim (tests/deploy.rs checks
# they agree), the Role lets it list and watch the namespace's pods. The image is the official
# one: Debian's prometheus package (deploy/prometheus/Dockerfile, used by the swarm stack) is
# built without Kubernetes discovery. Its storage is an emptyDir (metrics of a demo, not kept).
apiVersion: v1
kind: ServiceAccount
metadata:
  name: prometheus
  namespace: taskspace
  labels:
    app.kubernetes.io/name: prometheus
    app.kubernetes.io/part-of: taskspace
---
apiVersion: rbac.authorization.k8s.io/v1
kind: Role
metadata:
  name: prometheus
  namespace: taskspace
  labels:
    app.kubernetes.io/name: prometheus
    app.kubernetes.io/part-of: taskspace
rules:
  - apiGroups: [""]
    resources: ["pods"]
    verbs: ["get", "list", "watch"]
---
apiVersion: rbac.authorization.k8s.io/v1
kind: RoleBinding
metadata:
  name: prometheus
  namespace: taskspace
  labels:
    app.kubernetes.io/name: prometheus
    app.kubernetes.io/part-of: taskspace
roleRef:
  apiGroup: rbac.authorization.k8s.io
  kind: Role
  name: prometheus
subjects:
  - kind: ServiceAccount
    name: prometheus
    namespace: taskspace
---
apiVersion: v1
kind: ConfigMap
metadata:
  name: prometheus
  namespace: taskspace
  labels:
    app.kubernetes.io/name: prometheus
    app.kubernetes.io/part-of: taskspace
data:
  prometheus.yml: |
    # Prometheus' scrape configuration for Kubernetes (deploy/k8s/prometheus.yaml carries this same
    # text in its ConfigMap; tests/deploy.rs checks they agree). Every pod of Prometheus' own
    # namespace is discovered; a target is kept for each container port named `metrics` (the
    # planner's 9464, the sim's 9465), labelled with the pod's app.kubernetes.io/name as its job.
    # Needs the Role in deploy/k8s/prometheus.yaml (get, list, watch pods in the namespace).
    global:
      scrape_interval: 10s
      scrape_timeout: 5s
      evaluation_interval: 30s

    scrape_configs:
      - job_name: taskspace
        kubernetes_sd_configs:
          - role: pod
            namespaces:
              own_namespace: true
        relabel_configs:
          - source_labels: [__meta_kubernetes_pod_container_port_name]
            regex: metrics
            action: keep
          - source_labels: [__meta_kubernetes_pod_phase]
            regex: Running
            action: keep
          - source_labels: [__meta_kubernetes_pod_label_app_kubernetes_io_name]
            target_label: job
          - source_labels: [__meta_kubernetes_namespace]
            target_label: namespace
          - source_labels: [__meta_kubernetes_pod_name]
            target_label: pod
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: prometheus
  namespace: taskspace
  labels:
    app.kubernetes.io/name: prometheus
    app.kubernetes.io/part-of: taskspace
spec:
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: prometheus
  strategy:
    type: Recreate
  template:
    metadata:
      labels:
        app.kubernetes.io/name: prometheus
        app.kubernetes.io/part-of: taskspace
    spec:
      serviceAccountName: prometheus
      enableServiceLinks: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 65534
        runAsGroup: 65534
        fsGroup: 65534
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: prometheus
          image: quay.io/prometheus/prometheus:v3.5.0
          imagePullPolicy: IfNotPresent
          args: ["--config.file=/etc/prometheus/prometheus.yml", "--storage.tsdb.path=/prometheus", "--storage.tsdb.retention.time=2d", "--web.listen-address=0.0.0.0:9090"]
          ports:
            - name: web
              containerPort: 9090
              protocol: TCP
          readinessProbe:
            httpGet:
              path: /-/ready
              port: web
            periodSeconds: 5
          livenessProbe:
            httpGet:
              path: /-/healthy
              port: web
            initialDelaySeconds: 10
            periodSeconds: 10
          resources:
            requests:
              cpu: 50m
              memory: 128Mi
            limits:
              cpu: 500m
              memory: 512Mi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            runAsNonRoot: true
            runAsUser: 65534
            capabilities:
              drop: ["ALL"]
            seccompProfile:
              type: RuntimeDefault
          volumeMounts:
            - name: config
              mountPath: /etc/prometheus
              readOnly: true
            - name: data
              mountPath: /prometheus
      volumes:
        - name: config
          configMap:
            name: prometheus
        - name: data
          emptyDir:
            sizeLimit: 1Gi
---
apiVersion: v1
kind: Service
metadata:
  name: prometheus
  namespace: taskspace
  labels:
    app.kubernetes.io/name: prometheus
    app.kubernetes.io/part-of: taskspace
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: prometheus
  ports:
    - name: web
      port: 9090
      targetPort: web
      protocol: TCP
