# trajpred-server as a kustomize base: `kubectl apply -k deploy/kubernetes` after creating the
# weights ConfigMap (docs/DEPLOY.md):
#   kubectl create configmap trajpred-model \
#     --from-file=model.safetensors=models/cnn_lstm_sumo_finetuned_us101.safetensors
# Overlays set the image (images:), replicas, resources and TLS (deploy/kubernetes/tls).
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - deployment.yaml
  - services.yaml
  - disruption-budget.yaml
  - autoscaler.yaml
  - network-policy.yaml
images:
  - name: trajpred-server
    newTag: latest
