apiVersion: v1
kind: Service
metadata:
  name: srefiner
  labels:
    app.kubernetes.io/name: srefiner
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: srefiner
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      protocol: TCP
    - name: metrics
      port: 9464
      targetPort: metrics
      protocol: TCP
      appProtocol: http
