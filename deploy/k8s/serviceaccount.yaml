apiVersion: v1
kind: ServiceAccount
metadata:
  name: srefiner
  labels:
    app.kubernetes.io/name: srefiner
automountServiceAccountToken: false
