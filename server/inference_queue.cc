#include "server/inference_queue.h"

#include <algorithm>
#include <chrono>
#include <cstring>

#include "absl/strings/str_cat.h"
#include "model/core/scene_layout.h"

namespace trajpred::server {

InferenceQueue::InferenceQueue(Options options, BatchObserver observer,
                               DepthObserver depth_observer)
    : options_(options),
      observer_(std::move(observer)),
      depth_observer_(std::move(depth_observer)) {
  const int workers = std::max(1, options_.workers);
  for (int i = 0; i < workers; ++i) workers_.emplace_back([this] { Work(); });
}

InferenceQueue::~InferenceQueue() { Stop(); }

absl::Status InferenceQueue::Submit(InferenceJob job) {
  std::unique_lock<std::mutex> lock(mu_);
  if (stopping_) return absl::UnavailableError("the server is shutting down");
  // One job larger than the whole queue is still accepted into an empty queue, so a limit
  // below --max_batch_scenes cannot make a legal request impossible.
  if (queued_scenes_ > 0 && queued_scenes_ + job.n > options_.max_queued_scenes) {
    return absl::ResourceExhaustedError(
        absl::StrCat("the server's queue is full (", queued_scenes_, " scenes waiting, limit ",
                     options_.max_queued_scenes, "); retry with backoff"));
  }
  if (job.may_run_inline && options_.inline_when_idle && queue_.empty() && running_ == 0 &&
      job.n <= options_.max_batch) {
    ++running_;
    lock.unlock();
    std::vector<Queued> batch;
    batch.push_back(Queued{std::move(job), absl::Now()});
    thread_local std::vector<float> scenes, futures;
    thread_local std::vector<SlotMask> masks;
    RunBatch(batch, scenes, masks, futures);
    lock.lock();
    --running_;
    return absl::OkStatus();
  }
  queued_scenes_ += job.n;
  queue_.push_back(Queued{std::move(job), absl::Now()});
  if (depth_observer_) depth_observer_(queued_scenes_);
  lock.unlock();
  wake_.notify_one();
  return absl::OkStatus();
}

void InferenceQueue::Stop() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  wake_.notify_all();
  for (std::thread& t : workers_) {
    if (t.joinable()) t.join();
  }
}

int64_t InferenceQueue::queued_scenes() const {
  std::lock_guard<std::mutex> lock(mu_);
  return queued_scenes_;
}

bool InferenceQueue::TakeBatch(std::unique_lock<std::mutex>& lock, std::vector<Queued>* batch) {
  wake_.wait(lock, [this] { return !queue_.empty() || stopping_; });
  if (queue_.empty()) return false;  // stopping
  const absl::Time first_enqueued = queue_.front().enqueued;
  const ServedModel* model = queue_.front().job.model.get();
  int scenes = 0;
  auto gather = [&] {
    const int before = scenes;
    for (auto it = queue_.begin(); it != queue_.end() && scenes < options_.max_batch;) {
      const bool fits = scenes == 0 || scenes + it->job.n <= options_.max_batch;
      if (it->job.model.get() == model && fits) {
        scenes += it->job.n;
        queued_scenes_ -= it->job.n;
        batch->push_back(std::move(*it));
        it = queue_.erase(it);
      } else {
        ++it;
      }
    }
    if (depth_observer_ && scenes != before) depth_observer_(queued_scenes_);
  };
  gather();
  if (options_.max_delay > absl::ZeroDuration()) {
    const auto until =
        std::chrono::steady_clock::now() +
        absl::ToChronoMicroseconds(first_enqueued + options_.max_delay - absl::Now());
    while (scenes < options_.max_batch && !stopping_) {
      if (!wake_.wait_until(lock, until, [this] { return !queue_.empty() || stopping_; })) break;
      if (stopping_) break;
      gather();
      // Jobs for other models stay queued for another worker; do not spin on them.
      if (!queue_.empty()) {
        wake_.notify_one();
        break;
      }
    }
  }
  return true;
}

void InferenceQueue::Work() {
  std::vector<Queued> batch;
  std::vector<float> scenes;
  std::vector<float> futures;
  std::vector<SlotMask> masks;
  for (;;) {
    batch.clear();
    {
      std::unique_lock<std::mutex> lock(mu_);
      if (!TakeBatch(lock, &batch)) return;
      ++running_;
    }
    RunBatch(batch, scenes, masks, futures);
    std::lock_guard<std::mutex> lock(mu_);
    --running_;
  }
}

void InferenceQueue::RunBatch(std::vector<Queued>& batch, std::vector<float>& scenes,
                              std::vector<SlotMask>& masks, std::vector<float>& futures) {
  const absl::Time start = absl::Now();
  // Expired and cancelled jobs are answered without work.
  std::vector<Queued*> live;
  live.reserve(batch.size());
  int n = 0;
  bool masked = false;
  for (Queued& q : batch) {
    JobTiming timing{start - q.enqueued, absl::ZeroDuration(), 0};
    if (q.job.deadline <= start) {
      q.job.done(absl::DeadlineExceededError("the deadline passed while the call was queued"),
                 timing);
    } else if (q.job.cancelled && q.job.cancelled()) {
      q.job.done(absl::CancelledError("the call was cancelled"), timing);
    } else {
      live.push_back(&q);
      n += q.job.n;
      masked = masked || q.job.masks != nullptr;
    }
  }
  if (live.empty()) return;
  const Predictor& predictor = *live.front()->job.model->model.predictor;
  absl::Status status;
  if (live.size() == 1) {
    const InferenceJob& job = live.front()->job;
    status = predictor.Predict(absl::MakeConstSpan(job.scenes, job.n * kSceneFloats),
                               absl::MakeConstSpan(job.masks, job.masks != nullptr ? job.n : 0),
                               absl::MakeSpan(job.futures, job.n * kFutureFloats));
  } else {
    scenes.resize(static_cast<size_t>(n) * kSceneFloats);
    futures.resize(static_cast<size_t>(n) * kFutureFloats);
    // Masks only when a job has them; a job without takes every slot as present.
    masks.clear();
    size_t at = 0;
    for (Queued* q : live) {
      std::memcpy(scenes.data() + at * kSceneFloats, q->job.scenes,
                  q->job.n * kSceneFloats * sizeof(float));
      if (masked && q->job.masks != nullptr) {
        masks.insert(masks.end(), q->job.masks, q->job.masks + q->job.n);
      } else if (masked) {
        masks.insert(masks.end(), q->job.n, kAllSlots);
      }
      at += q->job.n;
    }
    status = predictor.Predict(scenes, masks, absl::MakeSpan(futures));
    at = 0;
    for (Queued* q : live) {
      std::memcpy(q->job.futures, futures.data() + at * kFutureFloats,
                  q->job.n * kFutureFloats * sizeof(float));
      at += q->job.n;
    }
  }
  const absl::Time end = absl::Now();
  if (observer_) observer_(n);
  for (Queued* q : live) {
    q->job.done(status, JobTiming{start - q->enqueued, end - start, n});
  }
}

}  // namespace trajpred::server
