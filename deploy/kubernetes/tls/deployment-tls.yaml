apiVersion: apps/v1
kind: Deployment
metadata:
  name: trajpred
spec:
  template:
    spec:
      containers:
        - name: server
          args:
            - --model=cnn_lstm=/models/model.safetensors
            - --address=0.0.0.0:50051
            - --metrics_address=0.0.0.0:9464
            - --log_format=json
            - --drain_delay=5s
            - --grace_period=20s
            - --grpc_memory_bytes=268435456
            - --tls_cert=/tls/tls.crt
            - --tls_key=/tls/tls.key
          startupProbe:
            exec:
              command: [trajpred-client, health, --target=127.0.0.1:50051, --service=liveness,
                        --timeout=1s, --tls_ca=/tls/ca.crt, --tls_server_name=trajpred]
          readinessProbe:
            exec:
              command: [trajpred-client, health, --target=127.0.0.1:50051,
                        --service=trajpred.v1.TrajectoryPredictor, --timeout=1s,
                        --tls_ca=/tls/ca.crt, --tls_server_name=trajpred]
          livenessProbe:
            exec:
              command: [trajpred-client, health, --target=127.0.0.1:50051, --service=liveness,
                        --timeout=2s, --tls_ca=/tls/ca.crt, --tls_server_name=trajpred]
          volumeMounts:
            - {name: tls, mountPath: /tls, readOnly: true}
      volumes:
        - name: tls
          secret: {secretName: trajpred-tls}
