#include "server/stream/stream_service.h"

#include <algorithm>
#include <chrono>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "server/event_log.h"

namespace trajpred::server {

StreamService::StreamService(ModelRegistry* registry, InferenceQueue* queue, Metrics* metrics,
                             Options options)
    : options_(std::move(options)),
      pipeline_(queue, metrics, options_.chunk_scenes, options_.max_result_bytes) {
  context_.registry = registry;
  context_.metrics = metrics;
  context_.pipeline = &pipeline_;
  context_.tracks = options_.tracks;
  context_.token = options_.token;
  context_.admit = [this](StreamReactor* stream) { return Admit(stream); };
  context_.remove = [this](StreamReactor* stream) { Remove(stream); };
}

StreamService::~StreamService() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  changed_.notify_all();
  if (straggler_thread_.joinable()) straggler_thread_.join();
}

grpc::ServerBidiReactor<v1::StreamRequest, v1::FrameResult>* StreamService::StreamScene(
    grpc::CallbackServerContext* ctx) {
  return new StreamReactor(&context_, ctx);
}

grpc::Status StreamService::Admit(StreamReactor* reactor) {
  std::lock_guard<std::mutex> lock(mu_);
  if (draining_) {
    ++drain_.refused;
    return grpc::Status(grpc::StatusCode::UNAVAILABLE, kStreamDrainMessage);
  }
  if (static_cast<int>(reactors_.size()) >= options_.max_streams) {
    return grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                        absl::StrCat("this server takes at most ", options_.max_streams,
                                     " concurrent streams (--stream_max_streams); retry later"));
  }
  reactors_.insert(reactor);
  return grpc::Status::OK;
}

void StreamService::Remove(StreamReactor* reactor) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    reactors_.erase(reactor);
    if (draining_) ++drain_.ended;
  }
  changed_.notify_all();
}

void StreamService::Drain(absl::Time deadline) {
  std::vector<std::pair<StreamReactor*, StreamReactor::Actions>> due;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (draining_) return;
    draining_ = true;
    drain_.open_at_start = static_cast<int>(reactors_.size());
    for (StreamReactor* r : reactors_) {
      StreamReactor::Actions actions;
      r->Drain(&actions);
      if (actions.any()) due.emplace_back(r, std::move(actions));
    }
  }
  // A reactor with actions to run has not finished, so it is alive until they have run.
  for (auto& [r, actions] : due) r->Run(actions);
  // Ahead of gRPC cancelling the calls at `deadline`: a tenth of the time left, at most 1 s.
  const absl::Duration left = std::max(absl::ZeroDuration(), deadline - absl::Now());
  const absl::Time when = deadline - std::min(absl::Seconds(1), left / 10);
  straggler_thread_ = std::thread([this, when] { EndStragglersAt(when); });
}

void StreamService::EndStragglersAt(absl::Time when) {
  std::vector<std::pair<StreamReactor*, StreamReactor::Actions>> due;
  {
    std::unique_lock<std::mutex> lock(mu_);
    const auto until =
        std::chrono::system_clock::now() +
        absl::ToChronoMicroseconds(std::max(absl::ZeroDuration(), when - absl::Now()));
    changed_.wait_until(lock, until, [this] { return reactors_.empty() || stopping_; });
    for (StreamReactor* r : reactors_) {
      StreamReactor::Actions actions;
      r->EndNow(&actions);
      if (actions.any()) due.emplace_back(r, std::move(actions));
    }
  }
  if (!due.empty()) {
    LogEvent("streams_ended_at_deadline", {{"streams", absl::StrCat(due.size())}});
  }
  for (auto& [r, actions] : due) r->Run(actions);
}

int StreamService::open_streams() const {
  std::lock_guard<std::mutex> lock(mu_);
  return static_cast<int>(reactors_.size());
}

StreamService::DrainCounts StreamService::drain_counts() const {
  std::lock_guard<std::mutex> lock(mu_);
  return drain_;
}

}  // namespace trajpred::server
