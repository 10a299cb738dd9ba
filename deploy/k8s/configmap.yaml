# Server settings (service/config.py ServiceConfig fields as SREFINER_<FIELD>), passed as env (envFrom).
# On SIGTERM the server reports NOT_SERVING, waits SREFINER_DRAIN_DELAY_S, then drains for at most
# SREFINER_GRACE_S; deployment.yaml's terminationGracePeriodSeconds exceeds preStop + both.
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
  SREFINER_MODEL_DIR: /opt/srefiner/models
  SREFINER_GRACE_S: "20"
  SREFINER_DRAIN_DELAY_S: "2"
  SREFINER_INTRA_OP_THREADS: "1"
  SREFINER_INTER_OP_THREADS: "1"
  SREFINER_INFERENCE_WORKERS: "1"
  SREFINER_MAX_BATCH_SCENES: "32"
  SREFINER_MAX_BATCH_AGENTS: "1024"
  SREFINER_MAX_QUEUE_DELAY_MS: "2"
  SREFINER_MAX_QUEUE: "256"
  OMP_NUM_THREADS: "1"
