# The namespace of every taskspace object (kustomization.yaml sets it on all of them). Pod
# Security Admission enforces the `restricted` profile here: every pod runs as non-root, with
# no privilege escalation, no capabilities and the runtime's seccomp profile.
apiVersion: v1
kind: Namespace
metadata:
  name: taskspace
  labels:
    app.kubernetes.io/part-of: taskspace
    pod-security.kubernetes.io/enforce: restricted
    pod-security.kubernetes.io/enforce-version: latest
