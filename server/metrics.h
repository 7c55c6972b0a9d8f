// The server's Prometheus metrics (served on their own port by main): requests by method and
// status code, latency histograms for queue / compute / total, forward-pass batch sizes, reloads
// and refusals by model, the version each model serves, the queue's depth and bound, whether health
// says SERVING, the SceneStream's open streams, frames by fate, vehicles per frame and frame
// latency, and the answers outside their model's trained range by model. Thread-safe.
#ifndef TRAJPRED_SERVER_METRICS_H_
#define TRAJPRED_SERVER_METRICS_H_

#include <array>
#include <cstdint>
#include <map>
#include <memory>
#include <string>

#include "absl/base/thread_annotations.h"
#include "absl/strings/string_view.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "prometheus/counter.h"
#include "prometheus/family.h"
#include "prometheus/gauge.h"
#include "prometheus/histogram.h"
#include "prometheus/registry.h"

namespace trajpred::server {

enum class Method { kPredict, kBatchPredict, kGetModelInfo, kListModels };
inline constexpr int kMethods = 4;
inline constexpr int kStatusCodes = 17;  // grpc::StatusCode 0..16

class Metrics {
 public:
  Metrics();
  Metrics(const Metrics&) = delete;
  Metrics& operator=(const Metrics&) = delete;

  std::shared_ptr<prometheus::Registry> registry() const { return registry_; }
  // Every metric in the Prometheus text format, as the /metrics endpoint serves them.
  std::string Text() const;

  // code is a grpc::StatusCode value.
  void RecordRequest(Method method, int code, absl::Duration total);
  void RecordQueue(Method method, absl::Duration queued);
  void RecordCompute(Method method, absl::Duration compute);
  void RecordBatch(int scenes);
  void RecordReload(absl::string_view model, bool ok);
  // Sets trajpred_model_version{model, version, architecture} = 1, removing the model's old one.
  void SetModelVersion(absl::string_view model, absl::string_view version,
                       absl::string_view architecture);
  void SetQueuedScenes(double scenes);
  // The queue's bound (--max_queued_scenes), so that alerts can compare the depth with it.
  void SetQueueCapacity(double scenes);
  // Mirrors the health service: 1 while SERVING, 0 while NOT_SERVING.
  void SetServing(bool serving);

  // SceneStream. A frame read is received; it then ends predicted (a result without error, even
  // with no vehicle to predict), refused (a result with an error: a bad frame, or its prediction
  // could not run) or skipped (superseded by a newer frame, or an error that found the stream's
  // result queue full). A frame still waiting when its stream is cancelled is none of these.
  void StreamOpened();
  void StreamClosed();
  void RecordStreamFrameReceived();
  // vehicles: the frame's vehicles; latency: from the frame's arrival to its result being ready
  // to write.
  void RecordStreamFramePredicted(int vehicles, absl::Duration latency);
  void RecordStreamFrameRefused();
  void RecordStreamFrameSkipped();
  // A refused frame whose answer was over the message limit (also counted refused).
  void RecordStreamResultTooLarge();

  // `scenes` answers of `model` (Predict, BatchPredict, SceneStream alike) whose ego was outside
  // the model's trained range (trajpred_outside_trained_range_total{model}); 0 records nothing.
  void RecordOutsideTrainedRange(absl::string_view model, int64_t scenes);

  // Unary calls begun and not yet answered (trajpred_calls_in_flight), and their bound
  // (--max_concurrent_calls).
  void AddCallsInFlight(double delta);
  void SetCallsCapacity(double calls);
  // Unary calls answered whose answer gRPC has not sent yet (trajpred_calls_undelivered), and
  // those cancelled for waiting longer than --send_timeout.
  void AddCallsUndelivered(double delta);
  void RecordSendTimeout();

 private:
  std::shared_ptr<prometheus::Registry> registry_;
  prometheus::Family<prometheus::Counter>& requests_;
  prometheus::Family<prometheus::Histogram>& latency_;
  prometheus::Family<prometheus::Histogram>& batch_;
  prometheus::Family<prometheus::Counter>& reloads_;
  prometheus::Family<prometheus::Gauge>& versions_;
  prometheus::Family<prometheus::Counter>& outside_range_;
  prometheus::Gauge* queued_;
  prometheus::Gauge* capacity_;
  prometheus::Gauge* serving_;
  prometheus::Gauge* streams_open_;
  prometheus::Counter* streams_opened_;
  prometheus::Counter* frames_received_;
  prometheus::Counter* frames_predicted_;
  prometheus::Counter* frames_refused_;
  prometheus::Counter* frames_skipped_;
  prometheus::Counter* results_too_large_;
  prometheus::Histogram* stream_vehicles_;
  prometheus::Histogram* frame_latency_;
  std::array<std::array<prometheus::Counter*, kStatusCodes>, kMethods> request_counters_{};
  std::array<std::array<prometheus::Histogram*, 3>, kMethods> latency_histograms_{};
  prometheus::Histogram* batch_histogram_;
  prometheus::Gauge* calls_in_flight_ = nullptr;
  prometheus::Gauge* calls_capacity_ = nullptr;
  prometheus::Gauge* calls_undelivered_ = nullptr;
  prometheus::Counter* send_timeouts_ = nullptr;
  absl::Mutex mu_;
  std::map<std::string, prometheus::Gauge*, std::less<>> version_gauges_ ABSL_GUARDED_BY(mu_);
};

}  // namespace trajpred::server

#endif  // TRAJPRED_SERVER_METRICS_H_
