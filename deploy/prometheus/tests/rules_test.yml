# promtool test rules deploy/prometheus/tests/rules_test.yml
rule_files:
  - ../rules/recording.yml
  - ../rules/alerts.yml

evaluation_interval: 15s

tests:
  # Slow 65-128 agent scenes: every observation lands in the (0.1, 0.15] bucket, so p99 is 0.1495 s
  # and the over-budget alert fires after 5 minutes; the fast 1-8 bucket (all <= 5 ms) does not.
  - interval: 15s
    input_series:
      - series: 'srefiner_scene_latency_seconds_bucket{method="Refine",agents="65-128",le="0.05"}'
        values: '0x40'
      - series: 'srefiner_scene_latency_seconds_bucket{method="Refine",agents="65-128",le="0.1"}'
        values: '0x40'
      - series: 'srefiner_scene_latency_seconds_bucket{method="Refine",agents="65-128",le="0.15"}'
        values: '0+10x40'
      - series: 'srefiner_scene_latency_seconds_bucket{method="Refine",agents="65-128",le="+Inf"}'
        values: '0+10x40'
      - series: 'srefiner_scene_latency_seconds_bucket{method="Refine",agents="1-8",le="0.005"}'
        values: '0+20x40'
      - series: 'srefiner_scene_latency_seconds_bucket{method="Refine",agents="1-8",le="+Inf"}'
        values: '0+20x40'
    promql_expr_test:
      # in units of 10 us (rounded) to compare exactly
      - expr: round(srefiner:scene_latency_seconds:p99_by_agents * 1e5)
        eval_time: 5m
        exp_samples:
          - labels: '{method="Refine",agents="65-128"}'
            value: 14950
          - labels: '{method="Refine",agents="1-8"}'
            value: 495
      - expr: srefiner:scene_latency_seconds:p50_by_agents{agents="65-128"}
        eval_time: 5m
        exp_samples:
          - labels: 'srefiner:scene_latency_seconds:p50_by_agents{method="Refine",agents="65-128"}'
            value: 0.125
    alert_rule_test:
      - alertname: SrefinerSceneLatencyP99OverBudget
        eval_time: 3m
        exp_alerts: []
      - alertname: SrefinerSceneLatencyP99OverBudget
        eval_time: 7m
        exp_alerts:
          - exp_labels:
              severity: warning
              method: Refine
              agents: "65-128"
            exp_annotations:
              summary: "SRefiner p99 per-scene latency over 50 ms (Refine, 65-128 agents)"
              description: "p99 is 149.5ms over the last minute."

  # 100 RPCs/s, of which 5/s are shed as queue_full and 1/s refused for deadline: 6 % shed ratio.
  - interval: 15s
    input_series:
      - series: 'srefiner_requests_total{method="Refine",code="OK"}'
        values: '0+1410x40'
      - series: 'srefiner_requests_total{method="Refine",code="RESOURCE_EXHAUSTED"}'
        values: '0+75x40'
      - series: 'srefiner_requests_total{method="Refine",code="DEADLINE_EXCEEDED"}'
        values: '0+15x40'
      - series: 'srefiner_rejections_total{reason="queue_full"}'
        values: '0+75x40'
      - series: 'srefiner_rejections_total{reason="deadline"}'
        values: '0+15x40'
      - series: 'srefiner_rejections_total{reason="invalid"}'
        values: '0+150x40'
    promql_expr_test:
      - expr: srefiner:shed:rate1m
        eval_time: 5m
        exp_samples:
          - labels: 'srefiner:shed:rate1m'
            value: 6
      - expr: srefiner:shed:ratio1m
        eval_time: 5m
        exp_samples:
          - labels: 'srefiner:shed:ratio1m'
            value: 0.06
    alert_rule_test:
      - alertname: SrefinerShedding
        eval_time: 7m
        exp_alerts:
          - exp_labels:
              severity: warning
            exp_annotations:
              summary: "SRefiner sheds 6% of RPCs (queue full or deadline)"
              description: "Scale out (HPA), or check srefiner_queue_depth and srefiner_batch_* for a slow model."

  # One instance not ready for 6 minutes, the other ready: only the first alerts. No NaN alert on a flat counter.
  - interval: 1m
    input_series:
      - series: 'srefiner_ready{instance="10.0.0.1:9464",job="srefiner"}'
        values: '0x10'
      - series: 'srefiner_ready{instance="10.0.0.2:9464",job="srefiner"}'
        values: '1x10'
      - series: 'srefiner_nonfinite_outputs_total{model="refiner",instance="10.0.0.2:9464"}'
        values: '3x10'
    alert_rule_test:
      - alertname: SrefinerNotReady
        eval_time: 4m
        exp_alerts: []
      - alertname: SrefinerNotReady
        eval_time: 6m
        exp_alerts:
          - exp_labels:
              severity: critical
              instance: "10.0.0.1:9464"
            exp_annotations:
              summary: "SRefiner 10.0.0.1:9464 not ready for 5 minutes"
              description: "Models not loaded or warmed, or the server is stuck draining."
      - alertname: SrefinerNonFiniteOutputs
        eval_time: 10m
        exp_alerts: []

  # A counter increase of NaN outputs fires at once.
  - interval: 1m
    input_series:
      - series: 'srefiner_nonfinite_outputs_total{model="refiner",instance="10.0.0.2:9464"}'
        values: '0 0 2 2 2'
    alert_rule_test:
      - alertname: SrefinerNonFiniteOutputs
        eval_time: 3m
        exp_alerts:
          - exp_labels:
              severity: critical
              model: refiner
            exp_annotations:
              summary: "SRefiner model refiner produced NaN/Inf outputs"
              description: "Affected scenes were answered INTERNAL; check the model version in srefiner_model_info."
