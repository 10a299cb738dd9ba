# Headless Service for Prometheus DNS service discovery (deploy/prometheus/prometheus.yml): one A record
# per pod, not-ready pods included, so that the server's srefiner_ready=0 is still scraped.
apiVersion: v1
kind: Service
metadata:
  name: srefiner-metrics
  labels:
    app.kubernetes.io/name: srefiner
spec:
  clusterIP: None
  publishNotReadyAddresses: true
  selector:
    app.kubernetes.io/name: srefiner
  ports:
    - name: metrics
      port: 9464
      targetPort: metrics
      protocol: TCP
