# Prometheus scrape config for SRefiner in Kubernetes. Every pod is found through the headless
# Service `srefiner-metrics` (deploy/k8s/service-metrics.yaml, publishNotReadyAddresses: one DNS A
# record per pod, ready or not, so SrefinerNotReady can fire) and scraped on its metrics port.
# (Debian's prometheus build has no kubernetes_sd; DNS SD works with every build.)
# Check: promtool check config deploy/prometheus/prometheus.yml
global:
  scrape_interval: 15s
  evaluation_interval: 15s

rule_files:
  - rules/recording.yml
  - rules/alerts.yml

scrape_configs:
  - job_name: srefiner
    scrape_interval: 10s
    metrics_path: /metrics
    dns_sd_configs:
      - names: [srefiner-metrics.srefiner.svc.cluster.local]
        type: A
        port: 9464
        refresh_interval: 30s
