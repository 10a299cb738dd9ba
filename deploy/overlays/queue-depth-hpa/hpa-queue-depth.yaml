- op: add
  path: /spec/metrics/-
  value:
    type: Pods
    pods:
      metric:
        name: srefiner_queue_depth
      target:
        type: AverageValue
        averageValue: "8"
