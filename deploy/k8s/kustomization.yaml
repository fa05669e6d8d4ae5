# kubectl apply -k deploy/k8s   (kustomize, built into kubectl)
# Every manifest here is listed (tests/deploy.rs checks it, and validates each against the
# Kubernetes schemas). On a real cluster, push the image and point at it:
#   (cd deploy/k8s && kustomize edit set image taskspace=REGISTRY/taskspace:TAG)
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: taskspace
resources:
  - namespace.yaml
  - planner.yaml
  - planner-pdb.yaml
  - planner-hpa.yaml
  - sim.yaml
  - prometheus.yaml
  - demo-job.yaml
