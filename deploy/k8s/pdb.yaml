apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: srefiner
  labels:
    app.kubernetes.io/name: srefiner
spec:
  maxUnavailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: srefiner
