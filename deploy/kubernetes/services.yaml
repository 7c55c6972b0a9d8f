# Two ways in. trajpred-headless resolves to every ready pod, so clients that balance
# themselves (trajpred-client/-load/replay with dns:///trajpred-headless:50051, round_robin)
# spread their calls over all replicas. trajpred is a ClusterIP Service: it balances TCP
# connections, so one long-lived gRPC channel stays on one pod; use it for occasional callers
# and for scraping.
apiVersion: v1
kind: Service
metadata:
  name: trajpred-headless
  labels: {app.kubernetes.io/name: trajpred}
spec:
  clusterIP: None
  selector: {app.kubernetes.io/name: trajpred}
  ports:
    - {name: grpc, port: 50051, targetPort: grpc}
---
apiVersion: v1
kind: Service
metadata:
  name: trajpred
  labels: {app.kubernetes.io/name: trajpred}
spec:
  type: ClusterIP
  selector: {app.kubernetes.io/name: trajpred}
  ports:
    - {name: grpc, port: 50051, targetPort: grpc}
    - {name: metrics, port: 9464, targetPort: metrics}
