# Planning is CPU-bound: scale the planner on its CPU use against its request (250m), from the
# Deployment's three replicas up to ten. Needs the metrics API (metrics-server) in the cluster.
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: planner
  namespace: taskspace
  labels:
    app.kubernetes.io/name: planner
    app.kubernetes.io/part-of: taskspace
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: planner
  minReplicas: 3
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
      policies:
        - type: Pods
          value: 1
          periodSeconds: 60
