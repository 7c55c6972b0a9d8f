# Adds replicas when the pods' CPU passes 70 % of their request: the model is CPU-bound, so CPU
# tracks load (docs/DEPLOY.md gives scenes/s per core for capacity planning).
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: trajpred
spec:
  scaleTargetRef: {apiVersion: apps/v1, kind: Deployment, name: trajpred}
  minReplicas: 3
  maxReplicas: 12
  metrics:
    - type: Resource
      resource:
        name: cpu
        target: {type: Utilization, averageUtilization: 70}
