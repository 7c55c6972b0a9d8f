# The base with its replicas as a StatefulSet (pods/), for `trajpred-client replay --sections=N`
# with each section on a replica of its own that keeps its name: list the pods in the client's
# --target (trajpred-0.trajpred-headless:50051,trajpred-1.trajpred-headless:50051,…) and fix
# --shuffle_seed, and section k stays on the same pod, coming back to it when the pod is
# replaced (docs/DEPLOY.md, "Sections across replicas"). Applied as the base is:
#   kubectl apply -k deploy/kubernetes-sections
# The autoscaler goes: the number of sections sets the replicas (`replicas:` below).
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - pods
replicas:
  - {name: trajpred, count: 3}
patches:
  - patch: |-
      $patch: delete
      apiVersion: apps/v1
      kind: Deployment
      metadata: {name: trajpred}
  - patch: |-
      $patch: delete
      apiVersion: autoscaling/v2
      kind: HorizontalPodAutoscaler
      metadata: {name: trajpred}
