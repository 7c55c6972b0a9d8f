# TLS for the base: add `components: [../tls]` (path from your overlay) after creating the
# Secret, e.g. with cert-manager or
#   kubectl create secret generic trajpred-tls --from-file=tls.crt --from-file=tls.key \
#     --from-file=ca.crt
# The server then serves only TLS; the probes run the image's client with the CA, so they keep
# working (a cluster's built-in gRPC probe cannot speak TLS).
apiVersion: kustomize.config.k8s.io/v1alpha1
kind: Component
patches:
  - path: deployment-tls.yaml
