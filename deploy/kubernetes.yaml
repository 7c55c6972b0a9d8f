# trajpred-server on Kubernetes: weights from a ConfigMap (kubectl create configmap trajpred-model
# --from-file=model.safetensors=models/cnn_lstm_us101.safetensors), hot-reloaded when the
# ConfigMap changes (the kubelet swaps the ..data symlink; the server follows it). The image is
# yours to build (Debian 12 + the runtime libraries of scripts/install-deps.sh + trajpred-server).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: trajpred
spec:
  replicas: 2
  selector:
    matchLabels: {app: trajpred}
  template:
    metadata:
      labels: {app: trajpred}
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9464"
    spec:
      terminationGracePeriodSeconds: 30
      containers:
        - name: server
          image: trajpred-server:latest
          args:
            - --model=cnn_lstm=/models/model.safetensors
            - --address=0.0.0.0:50051
            - --metrics_address=0.0.0.0:9464
            - --log_format=json
            - --grace_period=20s
          ports:
            - {name: grpc, containerPort: 50051}
            - {name: metrics, containerPort: 9464}
          readinessProbe:
            grpc: {port: 50051, service: trajpred.v1.TrajectoryPredictor}
            periodSeconds: 2
          # A real RPC, not TCP: a server whose gRPC listener stopped accepting still completes TCP
          # handshakes. "liveness" is SERVING whenever the server serves RPCs, even while a model
          # is missing (NOT_SERVING for "" then, which is not a crash).
          livenessProbe:
            grpc: {port: 50051, service: liveness}
            periodSeconds: 10
            timeoutSeconds: 2
            failureThreshold: 3
          lifecycle:
            preStop:
              exec: {command: ["sleep", "5"]}  # let the readiness probe see NOT_SERVING first
          resources:
            requests: {cpu: "2", memory: 256Mi}
          volumeMounts:
            - {name: model, mountPath: /models, readOnly: true}
      volumes:
        - name: model
          configMap: {name: trajpred-model}
---
apiVersion: v1
kind: Service
metadata:
  name: trajpred
spec:
  selector: {app: trajpred}
  ports:
    - {name: grpc, port: 50051, targetPort: grpc}
