# Alerts. The latency budget (50 ms per scene at p99) matches the server's histogram buckets
# (service/metrics.py LATENCY_BUCKETS holds 0.05 exactly, so the quantile is exact at the threshold).
groups:
  - name: srefiner.alerts
    rules:
      - alert: SrefinerSceneLatencyP99OverBudget
        expr: srefiner:scene_latency_seconds:p99_by_agents > 0.05
        for: 5m
        labels:
          severity: warning
        annotations:
          summary: "SRefiner p99 per-scene latency over 50 ms ({{ $labels.method }}, {{ $labels.agents }} agents)"
          description: "p99 is {{ $value | humanizeDuration }} over the last minute."
      - alert: SrefinerShedding
        expr: srefiner:shed:ratio1m > 0.01
        for: 5m
        labels:
          severity: warning
        annotations:
          summary: "SRefiner sheds {{ $value | humanizePercentage }} of RPCs (queue full or deadline)"
          description: "Scale out (HPA), or check srefiner_queue_depth and srefiner_batch_* for a slow model."
      - alert: SrefinerNotReady
        expr: max by (instance) (srefiner_ready) == 0
        for: 5m
        labels:
          severity: critical
        annotations:
          summary: "SRefiner {{ $labels.instance }} not ready for 5 minutes"
          description: "Models not loaded or warmed, or the server is stuck draining."
      - alert: SrefinerNonFiniteOutputs
        expr: sum by (model) (increase(srefiner_nonfinite_outputs_total[10m])) > 0
        labels:
          severity: critical
        annotations:
          summary: "SRefiner model {{ $labels.model }} produced NaN/Inf outputs"
          description: "Affected scenes were answered INTERNAL; check the model version in srefiner_model_info."
