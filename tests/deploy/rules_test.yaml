# promtool test rules: each alert of deploy/prometheus/rules.yaml fires when it should and not
# otherwise. Series are per minute unless said.
rule_files:
  - ../../deploy/prometheus/rules.yaml
evaluation_interval: 1m

tests:
  # A refusal: one model's refused series appears at 1 (its first refusal), another's grows.
  - interval: 1m
    input_series:
      - series: 'trajpred_model_reloads_total{job="trajpred",instance="a",model="cnn_lstm",result="refused"}'
        values: '_x5 1x30'
      - series: 'trajpred_model_reloads_total{job="trajpred",instance="a",model="fc_lstm",result="refused"}'
        values: '0x30 1x20'
      - series: 'trajpred_model_reloads_total{job="trajpred",instance="a",model="cnn_lstm",result="ok"}'
        values: '1+1x50'
    alert_rule_test:
      - eval_time: 3m
        alertname: TrajpredReloadRefused
        exp_alerts: []
      - eval_time: 7m
        alertname: TrajpredReloadRefused
        exp_alerts:
          - exp_labels: {severity: warning, job: trajpred, instance: a, model: cnn_lstm, result: refused}
            exp_annotations:
              summary: "a refused a weights file for model cnn_lstm"
              description: "The old weights keep serving. GetModelInfo (trajpred-client info --model cnn_lstm) shows last_reload_error; the server's log has model_refused."
      - eval_time: 32m
        alertname: TrajpredReloadRefused
        exp_alerts:
          - exp_labels: {severity: warning, job: trajpred, instance: a, model: fc_lstm, result: refused}
            exp_annotations:
              summary: "a refused a weights file for model fc_lstm"
              description: "The old weights keep serving. GetModelInfo (trajpred-client info --model fc_lstm) shows last_reload_error; the server's log has model_refused."
      # Ten minutes after the last refusal nothing is new.
      - eval_time: 45m
        alertname: TrajpredReloadRefused
        exp_alerts: []

  # NOT_SERVING for longer than 2 minutes; a short drain does not alert.
  - interval: 30s
    input_series:
      - series: 'trajpred_serving{job="trajpred",instance="a"}'
        values: '1 1 0 1 1 0 0 0 0 0 0 0'
      - series: 'trajpred_serving{job="trajpred",instance="b"}'
        values: '1x11'
    alert_rule_test:
      - eval_time: 1m30s
        alertname: TrajpredNotServing
        exp_alerts: []
      - eval_time: 5m30s
        alertname: TrajpredNotServing
        exp_alerts:
          - exp_labels: {severity: critical, job: trajpred, instance: a}
            exp_annotations:
              summary: "a is NOT_SERVING: no default model loaded"
              description: "trajpred-client list shows which model is not loaded; the log's model_refused says why its file was refused."

  # 10 % UNAVAILABLE fires; client mistakes (INVALID_ARGUMENT) at 50 % do not.
  - interval: 1m
    input_series:
      - series: 'trajpred_requests_total{job="trajpred",instance="a",method="Predict",code="OK"}'
        values: '0+900x20'
      - series: 'trajpred_requests_total{job="trajpred",instance="a",method="Predict",code="UNAVAILABLE"}'
        values: '0+100x20'
      - series: 'trajpred_requests_total{job="bad_callers",instance="c",method="Predict",code="OK"}'
        values: '0+100x20'
      - series: 'trajpred_requests_total{job="bad_callers",instance="c",method="Predict",code="INVALID_ARGUMENT"}'
        values: '0+100x20'
    alert_rule_test:
      - eval_time: 4m
        alertname: TrajpredHighErrorRatio
        exp_alerts: []
      - eval_time: 15m
        alertname: TrajpredHighErrorRatio
        exp_alerts:
          - exp_labels: {severity: warning, job: trajpred}
            exp_annotations:
              summary: "trajpred: 10% of calls fail"
              description: "UNAVAILABLE, RESOURCE_EXHAUSTED (queue full), DEADLINE_EXCEEDED or internal errors over 5 % of calls for 5 minutes."

  # Predict p99 over 100 ms: every call in the 0.2 s bucket for one job, in 5 ms for the other.
  - interval: 1m
    input_series:
      - series: 'trajpred_request_latency_seconds_bucket{job="slow",instance="a",method="Predict",stage="total",le="0.005"}'
        values: '0x20'
      - series: 'trajpred_request_latency_seconds_bucket{job="slow",instance="a",method="Predict",stage="total",le="0.2"}'
        values: '0+100x20'
      - series: 'trajpred_request_latency_seconds_bucket{job="slow",instance="a",method="Predict",stage="total",le="+Inf"}'
        values: '0+100x20'
      - series: 'trajpred_request_latency_seconds_bucket{job="fast",instance="b",method="Predict",stage="total",le="0.005"}'
        values: '0+100x20'
      - series: 'trajpred_request_latency_seconds_bucket{job="fast",instance="b",method="Predict",stage="total",le="0.2"}'
        values: '0+100x20'
      - series: 'trajpred_request_latency_seconds_bucket{job="fast",instance="b",method="Predict",stage="total",le="+Inf"}'
        values: '0+100x20'
    alert_rule_test:
      - eval_time: 3m
        alertname: TrajpredPredictLatencyHigh
        exp_alerts: []
      - eval_time: 15m
        alertname: TrajpredPredictLatencyHigh
        exp_alerts:
          - exp_labels: {severity: warning, job: slow}
            exp_annotations:
              summary: "slow: Predict p99 is 198.1ms (over 100 ms)"
              description: "The stage=queue and stage=compute latencies tell waiting for a worker from a slow forward pass; add replicas or workers, or lower --max_delay."

  # 90 % of the queue's bound for 3 minutes fires; 50 % does not.
  - interval: 1m
    input_series:
      - series: 'trajpred_queued_scenes{job="trajpred",instance="a"}'
        values: '0 0 900 900 900 900 900 900'
      - series: 'trajpred_queue_capacity_scenes{job="trajpred",instance="a"}'
        values: '1000x7'
      - series: 'trajpred_queued_scenes{job="trajpred",instance="b"}'
        values: '500x7'
      - series: 'trajpred_queue_capacity_scenes{job="trajpred",instance="b"}'
        values: '1000x7'
    alert_rule_test:
      - eval_time: 3m
        alertname: TrajpredQueueNearFull
        exp_alerts: []
      - eval_time: 5m
        alertname: TrajpredQueueNearFull
        exp_alerts:
          - exp_labels: {severity: warning, job: trajpred, instance: a}
            exp_annotations:
              summary: "a: inference queue 90% full"
              description: "Beyond --max_queued_scenes calls fail at once with RESOURCE_EXHAUSTED."

  # Two replicas on different versions: a 2-minute rollout is fine, a lasting split alerts.
  - interval: 1m
    input_series:
      - series: 'trajpred_model_version{job="trajpred",instance="a",model="cnn_lstm",version="aaa",architecture="cnn_lstm"}'
        values: '1x20'
      - series: 'trajpred_model_version{job="trajpred",instance="b",model="cnn_lstm",version="bbb",architecture="cnn_lstm"}'
        values: '_x2 1x18'
      - series: 'trajpred_model_version{job="trajpred",instance="c",model="cnn_lstm",version="aaa",architecture="cnn_lstm"}'
        values: '1x2'
      - series: 'trajpred_model_version{job="trajpred",instance="c",model="cnn_lstm",version="bbb",architecture="cnn_lstm"}'
        values: '_x2 1x18'
      - series: 'trajpred_model_version{job="trajpred",instance="a",model="vanilla_lstm",version="vvv",architecture="vanilla_lstm"}'
        values: '1x20'
      - series: 'trajpred_model_version{job="trajpred",instance="b",model="vanilla_lstm",version="vvv",architecture="vanilla_lstm"}'
        values: '1x20'
    alert_rule_test:
      - eval_time: 5m
        alertname: TrajpredVersionSkew
        exp_alerts: []
      - eval_time: 10m
        alertname: TrajpredVersionSkew
        exp_alerts:
          - exp_labels: {severity: warning, job: trajpred, model: cnn_lstm}
            exp_annotations:
              summary: "trajpred: model cnn_lstm is served in 2 versions"
              description: "trajpred_model_version shows which replica serves which SHA-256; check for TrajpredReloadRefused on the replicas left behind."
