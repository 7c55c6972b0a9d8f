#include "server/model_watcher.h"

#include <utility>

namespace trajpred::server {

ModelWatcher::ModelWatcher(ModelRegistry* registry, absl::Duration interval,
                           std::function<void(bool ignore_settle)> also_poll)
    : registry_(registry),
      interval_(interval),
      also_poll_(std::move(also_poll)),
      thread_([this] { Run(); }) {}

ModelWatcher::~ModelWatcher() { Stop(); }

void ModelWatcher::TriggerNow() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    triggered_ = true;
  }
  wake_.notify_one();
}

void ModelWatcher::Stop() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  wake_.notify_one();
  if (thread_.joinable()) thread_.join();
}

void ModelWatcher::Run() {
  for (;;) {
    bool now;
    {
      std::unique_lock<std::mutex> lock(mu_);
      const absl::Duration wait = interval_ > absl::ZeroDuration() ? interval_ : absl::Hours(24);
      wake_.wait_for(lock, absl::ToChronoMicroseconds(wait),
                     [this] { return triggered_ || stopping_; });
      if (stopping_) return;
      now = triggered_;
      triggered_ = false;
    }
    registry_->Poll(/*ignore_settle=*/now);
    if (also_poll_) also_poll_(now);
  }
}

}  // namespace trajpred::server
