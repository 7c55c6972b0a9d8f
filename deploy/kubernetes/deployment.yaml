# Replicas of trajpred-server. Probes run the image's own client (a real gRPC health call, and
# one that also works with TLS on: see the tls component), so no probe depends on a shell, a
# sleep binary or the cluster's gRPC probe support.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: trajpred
  labels: {app.kubernetes.io/name: trajpred}
spec:
  replicas: 3
  selector:
    matchLabels: {app.kubernetes.io/name: trajpred}
  strategy:
    rollingUpdate: {maxUnavailable: 0, maxSurge: 1}
  template:
    metadata:
      labels: {app.kubernetes.io/name: trajpred}
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9464"
    spec:
      # --drain_delay (answering while NOT_SERVING, so endpoints are removed first) plus
      # --grace_period (calls in flight finish), plus a margin.
      terminationGracePeriodSeconds: 30
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        seccompProfile: {type: RuntimeDefault}
      containers:
        - name: server
          image: trajpred-server
          imagePullPolicy: IfNotPresent
          args:
            - --model=cnn_lstm=/models/model.safetensors
            - --address=0.0.0.0:50051
            - --metrics_address=0.0.0.0:9464
            - --log_format=json
            - --drain_delay=5s
            - --grace_period=20s
            # gRPC's memory quota under the container's memory limit (its default is 1 GiB).
            - --grpc_memory_bytes=268435456
          ports:
            - {name: grpc, containerPort: 50051}
            - {name: metrics, containerPort: 9464}
          # Answers while the process serves gRPC, whatever the model's state.
          startupProbe:
            exec:
              command: [trajpred-client, health, --target=127.0.0.1:50051, --service=liveness,
                        --timeout=1s]
            periodSeconds: 1
            failureThreshold: 30
          # SERVING only while the default model serves and the server is not draining.
          readinessProbe:
            exec:
              command: [trajpred-client, health, --target=127.0.0.1:50051,
                        --service=trajpred.v1.TrajectoryPredictor, --timeout=1s]
            periodSeconds: 2
            timeoutSeconds: 2
          # Not readiness: a pod whose model file is missing is NOT_SERVING, not broken, and
          # restarting it would not bring the file.
          livenessProbe:
            exec:
              command: [trajpred-client, health, --target=127.0.0.1:50051, --service=liveness,
                        --timeout=2s]
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          resources:
            # --workers follows the CPU limit (the container's cgroup quota).
            requests: {cpu: "2", memory: 256Mi}
            limits: {cpu: "2", memory: 512Mi}
          securityContext:
            readOnlyRootFilesystem: true
            allowPrivilegeEscalation: false
            capabilities: {drop: [ALL]}
          volumeMounts:
            - {name: model, mountPath: /models, readOnly: true}
      volumes:
        # A ConfigMap holds at most 1 MiB (the shipped models are 0.2-0.4 MB). For larger
        # weights, mount a volume (a PersistentVolumeClaim, or an emptyDir an init container
        # fills) at /models instead: docs/DEPLOY.md.
        - name: model
          configMap:
            name: trajpred-model
            items:
              - {key: model.safetensors, path: model.safetensors}
