#include "server/metrics.h"

#include "absl/status/status.h"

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
      queued_(&prometheus::BuildGauge()
                   .Name("trajpred_queued_scenes")
                   .Help("Scenes waiting for an inference worker")
                   .Register(*registry_)
                   .Add({})) {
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
}

void Metrics::SetQueuedScenes(double scenes) { queued_->Set(scenes); }

}  // namespace trajpred::server
