apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
# Render: kubectl kustomize deploy/k8s   (apply: kubectl create namespace srefiner; kubectl apply -k deploy/k8s)
namespace: srefiner
labels:
  - pairs:
      app.kubernetes.io/part-of: srefiner
resources:
  - serviceaccount.yaml
  - configmap.yaml
  - deployment.yaml
  - service.yaml
  - service-grpc.yaml
  - service-metrics.yaml
  - hpa.yaml
  - pdb.yaml
  - networkpolicy.yaml
images:
  - name: srefiner
    newName: localhost/srefiner
    newTag: dev
