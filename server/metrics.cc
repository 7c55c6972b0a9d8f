#include "server/metrics.h"

#include <utility>

#include "absl/status/status.h"
#include "prometheus/text_serializer.h"

namespace trajpred::server {
namespace {

constexpr const char* kMethodNames[kMethods] = {"Predict", "BatchPredict", "GetModelInfo",
                                                "ListModels"};
enum Stage { kQueue, kCompute, kTotal };
constexpr const char* kStageNames[3] = {"queue", "compute", "total"};

// 10 µs … ~5 s, factor 2.
prometheus::Histogram::BucketBoundaries LatencyBuckets() {
  prometheus::Histogram::BucketBoundaries b;
  for (double v = 10e-6; v < 6.0; v *= 2) b.push_back(v);
  return b;
}

prometheus::Histogram::BucketBoundaries BatchBuckets() {
  return {1, 2, 4, 8, 16, 32, 64, 128, 256, 512, 1024, 2048, 4096};
}

prometheus::Gauge* AddGauge(prometheus::Registry& registry, const std::string& name,
                            const std::string& help) {
  return &prometheus::BuildGauge().Name(name).Help(help).Register(registry).Add({});
}

prometheus::Counter* AddCounter(prometheus::Registry& registry, const std::string& name,
                                const std::string& help) {
  return &prometheus::BuildCounter().Name(name).Help(help).Register(registry).Add({});
}

prometheus::Histogram* AddHistogram(prometheus::Registry& registry, const std::string& name,
                                    const std::string& help,
                                    prometheus::Histogram::BucketBoundaries buckets) {
  return &prometheus::BuildHistogram().Name(name).Help(help).Register(registry).Add(
      {}, std::move(buckets));
}

}  // namespace

Metrics::Metrics()
    : registry_(std::make_shared<prometheus::Registry>()),
      requests_(prometheus::BuildCounter()
                    .Name("trajpred_requests_total")
                    .Help("RPCs answered, by method and gRPC status code")
                    .Register(*registry_)),
      latency_(prometheus::BuildHistogram()
                   .Name("trajpred_request_latency_seconds")
                   .Help("Server-side latency by method and stage: queue (waiting for a worker), "
                         "compute (the forward pass), total (call received to answer sent)")
                   .Register(*registry_)),
      batch_(prometheus::BuildHistogram()
                 .Name("trajpred_batch_scenes")
                 .Help("Scenes per forward pass (dynamic batching of Predict, chunks of "
                       "BatchPredict)")
                 .Register(*registry_)),
      reloads_(prometheus::BuildCounter()
                   .Name("trajpred_model_reloads_total")
                   .Help("Weights files loaded (result=ok) and refused (result=refused)")
                   .Register(*registry_)),
      versions_(prometheus::BuildGauge()
                    .Name("trajpred_model_version")
                    .Help("1 for the version each model serves")
                    .Register(*registry_)),
      outside_range_(prometheus::BuildCounter()
                         .Name("trajpred_outside_trained_range_total")
                         .Help("Scenes answered (Predict, BatchPredict, SceneStream vehicles) "
                               "whose ego was outside the model's trained range (its weights' "
                               "trained_range metadata)")
                         .Register(*registry_)),
      queued_(&prometheus::BuildGauge()
                   .Name("trajpred_queued_scenes")
                   .Help("Scenes waiting for an inference worker")
                   .Register(*registry_)
                   .Add({})),
      capacity_(AddGauge(*registry_, "trajpred_queue_capacity_scenes",
                         "Scenes the inference queue holds at most (--max_queued_scenes)")),
      serving_(AddGauge(*registry_, "trajpred_serving",
                        "1 while health is SERVING (the default model has weights and the server "
                        "is not draining), else 0")),
      streams_open_(
          AddGauge(*registry_, "trajpred_stream_open_streams", "SceneStream calls open now")),
      streams_opened_(AddCounter(*registry_, "trajpred_stream_streams_total",
                                 "SceneStream calls admitted (opened past the stream limit)")),
      frames_received_(AddCounter(*registry_, "trajpred_stream_frames_received_total",
                                  "SceneStream frames read")),
      frames_predicted_(AddCounter(*registry_, "trajpred_stream_frames_predicted_total",
                                   "SceneStream frames answered with predictions")),
      frames_refused_(AddCounter(*registry_, "trajpred_stream_frames_refused_total",
                                 "SceneStream frames answered with an error (a bad frame, or its "
                                 "prediction could not run)")),
      frames_skipped_(AddCounter(*registry_, "trajpred_stream_frames_skipped_total",
                                 "SceneStream frames used for the tracks but not predicted (a "
                                 "newer frame superseded them)")),
      results_too_large_(AddCounter(*registry_, "trajpred_stream_results_too_large_total",
                                    "SceneStream frames refused because their answer was larger "
                                    "than --max_message_bytes")),
      stream_vehicles_(AddHistogram(*registry_, "trajpred_stream_frame_vehicles",
                                    "Vehicles in each predicted SceneStream frame",
                                    BatchBuckets())),
      frame_latency_(AddHistogram(*registry_, "trajpred_stream_frame_latency_seconds",
                                  "SceneStream frame arrival to its result ready to write",
                                  LatencyBuckets())) {
  for (int m = 0; m < kMethods; ++m) {
    for (int c = 0; c < kStatusCodes; ++c) {
      // grpc::StatusCode and absl::StatusCode number the codes alike.
      request_counters_[m][c] =
          &requests_.Add({{"method", kMethodNames[m]},
                          {"code", absl::StatusCodeToString(static_cast<absl::StatusCode>(c))}});
    }
    for (int s = 0; s < 3; ++s) {
      latency_histograms_[m][s] =
          &latency_.Add({{"method", kMethodNames[m]}, {"stage", kStageNames[s]}}, LatencyBuckets());
    }
  }
  batch_histogram_ = &batch_.Add({}, BatchBuckets());
  calls_in_flight_ =
      AddGauge(*registry_, "trajpred_calls_in_flight", "Unary calls received and not yet answered");
  calls_capacity_ = AddGauge(*registry_, "trajpred_calls_capacity",
                             "Unary calls in flight beyond which calls get RESOURCE_EXHAUSTED "
                             "(--max_concurrent_calls)");
  calls_undelivered_ = AddGauge(*registry_, "trajpred_calls_undelivered",
                                "Unary calls answered whose answer is not sent yet (the client "
                                "is not reading, or the network is slow)");
  send_timeouts_ = AddCounter(*registry_, "trajpred_calls_send_timeouts_total",
                              "Unary calls cancelled because their answer could not be sent "
                              "within --send_timeout");
}

std::string Metrics::Text() const {
  return prometheus::TextSerializer().Serialize(registry_->Collect());
}

void Metrics::RecordRequest(Method method, int code, absl::Duration total) {
  const int m = static_cast<int>(method);
  if (code < 0 || code >= kStatusCodes) code = 2;  // UNKNOWN
  request_counters_[m][code]->Increment();
  latency_histograms_[m][kTotal]->Observe(absl::ToDoubleSeconds(total));
}

void Metrics::RecordQueue(Method method, absl::Duration queued) {
  latency_histograms_[static_cast<int>(method)][kQueue]->Observe(absl::ToDoubleSeconds(queued));
}

void Metrics::RecordCompute(Method method, absl::Duration compute) {
  latency_histograms_[static_cast<int>(method)][kCompute]->Observe(absl::ToDoubleSeconds(compute));
}

void Metrics::RecordBatch(int scenes) { batch_histogram_->Observe(scenes); }

void Metrics::RecordReload(absl::string_view model, bool ok) {
  reloads_.Add({{"model", std::string(model)}, {"result", ok ? "ok" : "refused"}}).Increment();
}

void Metrics::SetModelVersion(absl::string_view model, absl::string_view version,
                              absl::string_view architecture) {
  absl::MutexLock lock(&mu_);
  auto it = version_gauges_.find(model);
  if (it != version_gauges_.end()) {
    versions_.Remove(it->second);
    version_gauges_.erase(it);
  }
  prometheus::Gauge& g = versions_.Add({{"model", std::string(model)},
                                        {"version", std::string(version)},
                                        {"architecture", std::string(architecture)}});
  g.Set(1);
  version_gauges_.emplace(std::string(model), &g);
  // The model's range counter exists from its first load, at 0, so that its rate is defined.
  outside_range_.Add({{"model", std::string(model)}});
}

void Metrics::SetQueuedScenes(double scenes) { queued_->Set(scenes); }

void Metrics::SetQueueCapacity(double scenes) { capacity_->Set(scenes); }

void Metrics::SetServing(bool serving) { serving_->Set(serving ? 1 : 0); }

void Metrics::StreamOpened() {
  streams_open_->Increment();
  streams_opened_->Increment();
}

void Metrics::StreamClosed() { streams_open_->Decrement(); }

void Metrics::RecordStreamFrameReceived() { frames_received_->Increment(); }

void Metrics::RecordStreamFramePredicted(int vehicles, absl::Duration latency) {
  frames_predicted_->Increment();
  stream_vehicles_->Observe(vehicles);
  frame_latency_->Observe(absl::ToDoubleSeconds(latency));
}

void Metrics::RecordStreamFrameRefused() { frames_refused_->Increment(); }

void Metrics::RecordStreamFrameSkipped() { frames_skipped_->Increment(); }

void Metrics::RecordStreamResultTooLarge() { results_too_large_->Increment(); }

void Metrics::RecordOutsideTrainedRange(absl::string_view model, int64_t scenes) {
  if (scenes <= 0) return;
  outside_range_.Add({{"model", std::string(model)}}).Increment(static_cast<double>(scenes));
}

void Metrics::AddCallsInFlight(double delta) { calls_in_flight_->Increment(delta); }

void Metrics::SetCallsCapacity(double calls) { calls_capacity_->Set(calls); }

void Metrics::AddCallsUndelivered(double delta) { calls_undelivered_->Increment(delta); }

void Metrics::RecordSendTimeout() { send_timeouts_->Increment(); }

}  // namespace trajpred::server
