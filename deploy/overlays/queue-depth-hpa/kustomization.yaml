apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
# The base plus an HPA metric on the per-pod queue depth (gauge `srefiner_queue_depth`).
# Needs a custom-metrics adapter (e.g. prometheus-adapter) that serves `srefiner_queue_depth` for pods.
resources:
  - ../../k8s
patches:
  - path: hpa-queue-depth.yaml
    target:
      kind: HorizontalPodAutoscaler
      name: srefiner
