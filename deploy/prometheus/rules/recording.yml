# Recording rules over the server's metrics (names: service/METRICS.md).
groups:
  - name: srefiner.recording
    rules:
      # Per-scene latency quantiles by method and agent-count bucket ("1-8" .. "65-128").
      - record: srefiner:scene_latency_seconds:p50_by_agents
        expr: >-
          histogram_quantile(0.5,
          sum by (le, method, agents) (rate(srefiner_scene_latency_seconds_bucket[1m])))
      - record: srefiner:scene_latency_seconds:p99_by_agents
        expr: >-
          histogram_quantile(0.99,
          sum by (le, method, agents) (rate(srefiner_scene_latency_seconds_bucket[1m])))
      # End-to-end RPC latency p99 by method.
      - record: srefiner:request_latency_seconds:p99
        expr: >-
          histogram_quantile(0.99,
          sum by (le, method) (rate(srefiner_request_latency_seconds_bucket[1m])))
      # Shed work (rejected before running: queue full or deadline unmeetable), per second and as a
      # fraction of all RPCs.
      - record: srefiner:shed:rate1m
        expr: sum(rate(srefiner_rejections_total{reason=~"queue_full|deadline"}[1m]))
      - record: srefiner:shed:ratio1m
        expr: >-
          sum(rate(srefiner_rejections_total{reason=~"queue_full|deadline"}[1m]))
          / clamp_min(sum(rate(srefiner_requests_total[1m])), 1e-9)
      - record: srefiner:rejections:rate1m
        expr: sum by (reason) (rate(srefiner_rejections_total[1m]))
