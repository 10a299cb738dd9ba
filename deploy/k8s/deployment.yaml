apiVersion: apps/v1
kind: Deployment
metadata:
  name: srefiner
  labels:
    app.kubernetes.io/name: srefiner
    app.kubernetes.io/component: server
spec:
  replicas: 2
  revisionHistoryLimit: 3
  selector:
    matchLabels:
      app.kubernetes.io/name: srefiner
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxSurge: 1
      maxUnavailable: 0
  template:
    metadata:
      labels:
        app.kubernetes.io/name: srefiner
        app.kubernetes.io/component: server
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9464"
        prometheus.io/path: /metrics
    spec:
      serviceAccountName: srefiner
      automountServiceAccountToken: false
      # preStop sleep (5 s) + SREFINER_DRAIN_DELAY_S (2 s) + SREFINER_GRACE_S (20 s) + margin (8 s).
      terminationGracePeriodSeconds: 35
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      topologySpreadConstraints:
        - maxSkew: 1
          topologyKey: kubernetes.io/hostname
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              app.kubernetes.io/name: srefiner
      containers:
        - name: srefiner
          image: srefiner
          imagePullPolicy: IfNotPresent
          envFrom:
            - configMapRef:
                name: srefiner-config
          ports:
            - name: grpc
              containerPort: 50051
              protocol: TCP
            - name: metrics
              containerPort: 9464
              protocol: TCP
            - name: health
              containerPort: 8086
              protocol: TCP
          # Native gRPC probes on grpc.health.v1, on the plaintext health-only port (the gRPC port needs TLS
          # and a token, which kubelet's probes cannot give): "liveness" only reports that the process serves;
          # the readiness name goes NOT_SERVING first on SIGTERM, so traffic drains before the listener stops.
          startupProbe:
            grpc:
              port: 8086
              service: liveness
            periodSeconds: 2
            failureThreshold: 30
          readinessProbe:
            grpc:
              port: 8086
              service: srefiner.v1.RefinerService
            periodSeconds: 5
            timeoutSeconds: 2
            failureThreshold: 2
          livenessProbe:
            grpc:
              port: 8086
              service: liveness
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          lifecycle:
            # Keep serving while endpoints and load balancers drop this pod, then SIGTERM starts the drain.
            preStop:
              sleep:
                seconds: 5
          resources:
            requests:
              cpu: "1"
              memory: 512Mi
            limits:
              cpu: "2"
              memory: 1Gi
          securityContext:
            runAsNonRoot: true
            runAsUser: 10001
            runAsGroup: 10001
            readOnlyRootFilesystem: true
            allowPrivilegeEscalation: false
            privileged: false
            capabilities:
              drop:
                - ALL
            seccompProfile:
              type: RuntimeDefault
          volumeMounts:
            - name: tmp
              mountPath: /tmp
            - name: tls
              mountPath: /etc/srefiner/tls
              readOnly: true
            - name: tokens
              mountPath: /etc/srefiner/auth
              readOnly: true
      volumes:
        - name: tmp
          emptyDir:
            medium: Memory
            sizeLimit: 16Mi
        # kubectl -n srefiner create secret tls srefiner-tls --cert=server.crt --key=server.key
        - name: tls
          secret:
            secretName: srefiner-tls
            defaultMode: 0440
        # kubectl -n srefiner create secret generic srefiner-tokens --from-file=tokens=./tokens
        - name: tokens
          secret:
            secretName: srefiner-tokens
            defaultMode: 0440
