// Runs ModelRegistry::Poll every interval on its own thread, and at once when asked (SIGHUP),
// with whatever else the server reloads on the same beat (the token file) after it. A failed poll
// never stops the watching.
#ifndef TRAJPRED_SERVER_MODEL_WATCHER_H_
#define TRAJPRED_SERVER_MODEL_WATCHER_H_

#include <condition_variable>
#include <functional>
#include <mutex>
#include <thread>

#include "absl/time/time.h"
#include "server/model_registry.h"

namespace trajpred::server {

class ModelWatcher {
 public:
  // interval ≤ 0 polls only when triggered. `also_poll`, if set, runs after every registry poll
  // with the same ignore_settle.
  ModelWatcher(ModelRegistry* registry, absl::Duration interval,
               std::function<void(bool ignore_settle)> also_poll = {});
  ~ModelWatcher();  // Stop()
  ModelWatcher(const ModelWatcher&) = delete;
  ModelWatcher& operator=(const ModelWatcher&) = delete;

  // Polls as soon as the watcher thread is free, taking files as complete (no settle wait).
  // Async-signal-unsafe: call from a normal thread.
  void TriggerNow();
  void Stop();

 private:
  void Run();

  ModelRegistry* const registry_;
  const absl::Duration interval_;
  const std::function<void(bool ignore_settle)> also_poll_;
  std::mutex mu_;
  std::condition_variable wake_;
  bool triggered_ = false;  // guarded by mu_
  bool stopping_ = false;   // guarded by mu_
  std::thread thread_;
};

}  // namespace trajpred::server

#endif  // TRAJPRED_SERVER_MODEL_WATCHER_H_
