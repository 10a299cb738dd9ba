# Headless Service for gRPC clients: one A record per ready pod, so a client that resolves
# dns:///srefiner-grpc.srefiner.svc.cluster.local:50051 with the round_robin policy opens a
# connection to every replica and spreads its calls (a ClusterIP Service would pin each HTTP/2
# connection, and so every call of a client, to one pod). The servers close connections after
# max_connection_age_s (ConfigMap), so clients re-resolve as pods come and go.
apiVersion: v1
kind: Service
metadata:
  name: srefiner-grpc
  labels:
    app.kubernetes.io/name: srefiner
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: srefiner
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      protocol: TCP
      appProtocol: grpc
