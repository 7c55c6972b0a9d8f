#include "server/model_watcher.h"

namespace trajpred::server {

ModelWatcher::ModelWatcher(ModelRegistry* registry, absl::Duration interval)
    : registry_(registry), interval_(interval), thread_([this] { Run(); }) {}

ModelWatcher::~ModelWatcher() { Stop(); }

void ModelWatcher::TriggerNow() {
  absl::MutexLock lock(&mu_);
  triggered_ = true;
}

void ModelWatcher::Stop() {
  {
    absl::MutexLock lock(&mu_);
    stopping_ = true;
  }
  if (thread_.joinable()) thread_.join();
}

void ModelWatcher::Run() {
  for (;;) {
    bool now;
    {
      absl::MutexLock lock(&mu_);
      auto woken = [this]() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) { return triggered_ || stopping_; };
      const absl::Duration wait = interval_ > absl::ZeroDuration() ? interval_ : absl::Hours(24);
      mu_.AwaitWithTimeout(absl::Condition(&woken), wait);
      if (stopping_) return;
      now = triggered_;
      triggered_ = false;
    }
    registry_->Poll(/*ignore_settle=*/now);
  }
}

}  // namespace trajpred::server
