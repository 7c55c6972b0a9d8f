# gRPC from any pod of the namespace, /metrics from the monitoring namespace only, and no
# egress at all: the server calls nothing (weights come from the mounted volume).
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: trajpred
spec:
  podSelector:
    matchLabels: {app.kubernetes.io/name: trajpred}
  policyTypes: [Ingress, Egress]
  ingress:
    - from:
        - podSelector: {}
      ports:
        - {port: 50051, protocol: TCP}
    - from:
        - namespaceSelector:
            matchLabels: {kubernetes.io/metadata.name: monitoring}
      ports:
        - {port: 9464, protocol: TCP}
