# Server settings (service/config.py ServiceConfig fields as SREFINER_<FIELD>), passed as env (envFrom).
# On SIGTERM the server reports NOT_SERVING, waits SREFINER_DRAIN_DELAY_S, then drains for at most
# SREFINER_GRACE_S; deployment.yaml's terminationGracePeriodSeconds exceeds preStop + both.
# Secure by default: the gRPC port speaks TLS and needs a bearer token (both from Secrets mounted by
# deployment.yaml; create them first, see deploy/README.md); probes use the plaintext health-only port;
# networkpolicy.yaml admits the gRPC port from labelled clients and the metrics port from Prometheus only.
apiVersion: v1
kind: ConfigMap
metadata:
  name: srefiner-config
  labels:
    app.kubernetes.io/name: srefiner
data:
  SREFINER_HOST: "0.0.0.0"
  SREFINER_PORT: "50051"
  SREFINER_METRICS_PORT: "9464"
  SREFINER_HEALTH_PORT: "8086"
  SREFINER_TLS_CERT: /etc/srefiner/tls/tls.crt
  SREFINER_TLS_KEY: /etc/srefiner/tls/tls.key
  SREFINER_TOKEN_FILE: /etc/srefiner/auth/tokens
  SREFINER_MAX_CONCURRENT_STREAMS: "64"
  SREFINER_MAX_CONNECTION_AGE_S: "300"
  SREFINER_MAX_CONNECTION_AGE_GRACE_S: "30"
  SREFINER_MODEL_DIR: /opt/srefiner/models
  SREFINER_GRACE_S: "20"
  SREFINER_DRAIN_DELAY_S: "2"
  SREFINER_INTRA_OP_THREADS: "1"
  SREFINER_INTER_OP_THREADS: "1"
  SREFINER_INFERENCE_WORKERS: "1"
  SREFINER_WORKER_NICE: "10"
  SREFINER_MAX_BATCH_SCENES: "4"
  SREFINER_MAX_BATCH_AGENTS: "256"
  SREFINER_MAX_BATCH_PADDING: "0.1"
  SREFINER_MAX_QUEUE_DELAY_MS: "2"
  SREFINER_MAX_QUEUE: "256"
  SREFINER_MAX_QUEUE_WAIT_MS: "800"
  SREFINER_OVERLOAD_QUEUE_WAIT_MS: "20"
  SREFINER_LANE_CACHE: "256"
  OMP_NUM_THREADS: "1"
