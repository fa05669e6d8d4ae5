# At most one planner pod down at a time for voluntary disruptions (node drains, upgrades):
# with three replicas, two keep serving while a client fails over.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: planner
  namespace: taskspace
  labels:
    app.kubernetes.io/name: planner
    app.kubernetes.io/part-of: taskspace
spec:
  maxUnavailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: planner
