# The base plus a StatefulSet whose pod template is copied from the base's Deployment. The
# Deployment is removed one level up (../kustomization.yaml): kustomize deletes by patch before
# it copies by replacement, so the copy must be made here first.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - ../../kubernetes
  - statefulset.yaml
replacements:
  - source: {kind: Deployment, name: trajpred, fieldPath: spec.template}
    targets:
      - select: {kind: StatefulSet, name: trajpred}
        fieldPaths: [spec.template]
