# The replicas as a StatefulSet: pod N is trajpred-N, reachable as
# trajpred-N.trajpred-headless:50051 through the base's headless Service, and a pod that is
# replaced comes back under the same name. Its pod template is the base Deployment's
# (kustomization.yaml copies it), so both variants run the same container.
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: trajpred
  labels: {app.kubernetes.io/name: trajpred}
spec:
  serviceName: trajpred-headless
  replicas: 3
  # The pods start and stop together: none waits for another's readiness.
  podManagementPolicy: Parallel
  updateStrategy:
    type: RollingUpdate
  selector:
    matchLabels: {app.kubernetes.io/name: trajpred}
  template: {}
