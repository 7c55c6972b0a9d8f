# Prometheus alerting rules for trajpred-server (load with `rule_files:`; the scrape job's
# targets are the servers' --metrics_address). Thresholds are starting points: tune them to the
# traffic. Checked by `promtool check rules` and unit-tested (tests/deploy/rules_test.yaml).
groups:
  - name: trajpred
    rules:
      - alert: TrajpredReloadRefused
        # A refusal's series appears at 1 when the first file is refused, which increase()
        # cannot see: a series new in the last 10 minutes counts too.
        expr: |
          increase(trajpred_model_reloads_total{result="refused"}[10m]) > 0
          or (trajpred_model_reloads_total{result="refused"} > 0
              unless trajpred_model_reloads_total{result="refused"} offset 10m)
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.instance }} refused a weights file for model {{ $labels.model }}"
          description: >-
            The old weights keep serving. GetModelInfo (trajpred-client info --model
            {{ $labels.model }}) shows last_reload_error; the server's log has model_refused.

      - alert: TrajpredNotServing
        # Health is NOT_SERVING: the default model has no weights that passed the checks, or the
        # server is draining (which lasts --grace_period, far less than `for`).
        expr: trajpred_serving == 0
        for: 2m
        labels:
          severity: critical
        annotations:
          summary: "{{ $labels.instance }} is NOT_SERVING: no default model loaded"
          description: >-
            trajpred-client list shows which model is not loaded; the log's model_refused says
            why its file was refused.

      - alert: TrajpredHighErrorRatio
        # Server-side failures only: the caller's own mistakes (INVALID_ARGUMENT, NOT_FOUND,
        # UNAUTHENTICATED, CANCELLED) do not count.
        expr: |
          sum by (job) (rate(trajpred_requests_total{code!~"OK|INVALID_ARGUMENT|NOT_FOUND|UNAUTHENTICATED|CANCELLED"}[5m]))
            / sum by (job) (rate(trajpred_requests_total[5m]))
          > 0.05
        for: 5m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.job }}: {{ $value | humanizePercentage }} of calls fail"
          description: >-
            UNAVAILABLE, RESOURCE_EXHAUSTED (queue full), DEADLINE_EXCEEDED or internal errors
            over 5 % of calls for 5 minutes.

      - alert: TrajpredPredictLatencyHigh
        expr: |
          histogram_quantile(0.99,
            sum by (job, le) (rate(trajpred_request_latency_seconds_bucket{method="Predict",stage="total"}[5m])))
          > 0.1
        for: 5m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.job }}: Predict p99 is {{ $value | humanizeDuration }} (over 100 ms)"
          description: >-
            The stage=queue and stage=compute latencies tell waiting for a worker from a slow
            forward pass; add replicas or workers, or lower --max_delay.

      - alert: TrajpredQueueNearFull
        expr: trajpred_queued_scenes / trajpred_queue_capacity_scenes > 0.8
        for: 2m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.instance }}: inference queue {{ $value | humanizePercentage }} full"
          description: >-
            Beyond --max_queued_scenes calls fail at once with RESOURCE_EXHAUSTED.

      - alert: TrajpredVersionSkew
        # Replicas of one job serving different weights for the same model name: a rollout that
        # did not reach every pod, or a file that some replicas refused.
        expr: count by (job, model) (count by (job, model, version) (trajpred_model_version == 1)) > 1
        for: 5m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.job }}: model {{ $labels.model }} is served in {{ $value }} versions"
          description: >-
            trajpred_model_version shows which replica serves which SHA-256; check for
            TrajpredReloadRefused on the replicas left behind.
