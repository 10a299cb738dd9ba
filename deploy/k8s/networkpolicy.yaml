# Least exposure: only the gRPC port from pods labelled srefiner.io/client=true (any namespace), the metrics
# port from Prometheus pods, and the plaintext health-only port (it answers grpc.health.v1 and nothing else,
# for probes and health-checking clients). Everything else inbound is dropped.
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: srefiner
  labels:
    app.kubernetes.io/name: srefiner
spec:
  podSelector:
    matchLabels:
      app.kubernetes.io/name: srefiner
  policyTypes:
    - Ingress
  ingress:
    - from:
        - namespaceSelector: {}
          podSelector:
            matchLabels:
              srefiner.io/client: "true"
      ports:
        - port: grpc
          protocol: TCP
    - from:
        - namespaceSelector: {}
          podSelector:
            matchLabels:
              app.kubernetes.io/name: prometheus
      ports:
        - port: metrics
          protocol: TCP
    - ports:
        - port: health
          protocol: TCP
