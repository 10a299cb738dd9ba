# CPU-based autoscaling (works with metrics-server alone). For scaling on the server's own queue depth
# (the `srefiner_queue_depth` gauge through a custom-metrics adapter), render deploy/overlays/queue-depth-hpa.
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: srefiner
  labels:
    app.kubernetes.io/name: srefiner
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: srefiner
  minReplicas: 2
  maxReplicas: 10
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
  behavior:
    scaleDown:
      stabilizationWindowSeconds: 300
      policies:
        - type: Pods
          value: 1
          periodSeconds: 60
    scaleUp:
      stabilizationWindowSeconds: 0
      policies:
        - type: Percent
          value: 100
          periodSeconds: 30
