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
