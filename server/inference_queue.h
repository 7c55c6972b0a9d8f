// The server's inference workers: a bounded queue of prediction jobs and a pool of threads that
// coalesce concurrent jobs for the same weights into one batched forward pass.
//
// A worker takes the oldest job and every queued job on the same ServedModel up to max_batch
// scenes (waiting up to max_delay for more when the batch is not full), drops jobs whose
// deadline has passed or that were cancelled (no work is done for them), runs one Predict and
// completes each job. Submit never blocks: a full queue is RESOURCE_EXHAUSTED. Thread-safe;
// no gRPC here, so it is tested in-process under TSan.
#ifndef TRAJPRED_SERVER_INFERENCE_QUEUE_H_
#define TRAJPRED_SERVER_INFERENCE_QUEUE_H_

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "absl/status/status.h"
#include "absl/time/time.h"
#include "model/core/scene_layout.h"
#include "server/model_registry.h"

namespace trajpred::server {

// How one job went, for metrics.
struct JobTiming {
  absl::Duration queued;   // Submit → the worker took it
  absl::Duration compute;  // the forward pass that included it
  int batch_scenes = 0;    // scenes in that forward pass
};

struct InferenceJob {
  std::shared_ptr<const ServedModel> model;  // the weights this job finishes on
  const float* scenes = nullptr;             // n · kSceneFloats, owned by the caller
  float* futures = nullptr;                  // n · kFutureFloats, owned by the caller
  // n slot masks (model/core/scene_layout.h), owned by the caller; null: every slot present.
  const SlotMask* masks = nullptr;
  int n = 0;
  absl::Time deadline = absl::InfiniteFuture();
  std::function<bool()> cancelled;  // may be empty
  // With Options::inline_when_idle, a job that finds the server idle is computed on the
  // submitting thread, inside Submit (no hand-off to a worker).
  bool may_run_inline = false;
  // Called exactly once, from a worker or (may_run_inline) inside Submit, with OK,
  // DEADLINE_EXCEEDED, CANCELLED, or the predictor's error. The buffers must live until then.
  std::function<void(const absl::Status&, const JobTiming&)> done;
};

class InferenceQueue {
 public:
  struct Options {
    int workers = 2;
    int max_batch = 64;                               // scenes coalesced into one forward pass
    absl::Duration max_delay = absl::ZeroDuration();  // wait for a fuller batch, at most
    int64_t max_queued_scenes = 16384;                // beyond this Submit sheds load
    // No forward pass running and nothing queued: compute may_run_inline jobs on the caller's
    // thread, saving a thread hand-off (measured: lower latency at concurrency 1, no loss at 32,
    // docs/BENCHMARKS.md). Under load forward passes are running, so jobs queue and batch.
    bool inline_when_idle = true;
  };
  // Told the size of every forward pass.
  using BatchObserver = std::function<void(int scenes)>;
  // Told queued_scenes() each time it changes, under the queue's lock so that the values arrive
  // in order: it must be quick and must not call the queue.
  using DepthObserver = std::function<void(int64_t queued_scenes)>;

  explicit InferenceQueue(Options options, BatchObserver observer = nullptr,
                          DepthObserver depth_observer = nullptr);
  ~InferenceQueue();  // Stop()
  InferenceQueue(const InferenceQueue&) = delete;
  InferenceQueue& operator=(const InferenceQueue&) = delete;

  // ResourceExhausted when the queue is full, Unavailable after Stop. On error `done` is not
  // called.
  absl::Status Submit(InferenceJob job);

  // Finishes every queued job, then joins the workers.
  void Stop();

  int64_t queued_scenes() const;
  const Options& options() const { return options_; }

 private:
  struct Queued {
    InferenceJob job;
    absl::Time enqueued;
  };
  void Work();
  // Takes the next batch off the queue; false when stopping and empty.
  bool TakeBatch(std::unique_lock<std::mutex>& lock, std::vector<Queued>* batch);
  void RunBatch(std::vector<Queued>& batch, std::vector<float>& scenes,
                std::vector<SlotMask>& masks, std::vector<float>& futures);

  const Options options_;
  const BatchObserver observer_;
  const DepthObserver depth_observer_;
  // std::mutex rather than absl::Mutex: Debian's Abseil is not built for TSan.
  mutable std::mutex mu_;
  std::condition_variable wake_;
  std::deque<Queued> queue_;   // guarded by mu_
  int64_t queued_scenes_ = 0;  // guarded by mu_
  int running_ = 0;            // forward passes in progress, guarded by mu_
  bool stopping_ = false;      // guarded by mu_
  std::vector<std::thread> workers_;
};

}  // namespace trajpred::server

#endif  // TRAJPRED_SERVER_INFERENCE_QUEUE_H_
