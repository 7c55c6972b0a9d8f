// The batching queue in-process (runs under TSan), with a predictor the test can hold still so
// that what gets batched, dropped or shed does not depend on timing.
#include "server/inference_queue.h"

#include <atomic>
#include <condition_variable>
#include <mutex>
#include <optional>
#include <thread>

#include "gtest/gtest.h"
#include "model/core/model_params.h"
#include "model/weights/model_file.h"

namespace trajpred::server {
namespace {

// Answers scene[0] + 1 for every future value; blocks in each call while the gate is closed.
class GatePredictor : public Predictor {
 public:
  Architecture architecture() const override { return Architecture::kConstantVelocity; }
  void Open() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      open_ = true;
    }
    cv_.notify_all();
  }
  void WaitUntilEntered(int calls) const {
    std::unique_lock<std::mutex> lock(mu_);
    cv_.wait(lock, [&] { return calls_ >= calls; });
  }
  std::vector<int> batches() const {
    std::lock_guard<std::mutex> lock(mu_);
    return batches_;
  }

 protected:
  void PredictBatch(const float* scenes, const SlotMask* /*masks*/, int n,
                    float* futures) const override {
    std::unique_lock<std::mutex> lock(mu_);
    ++calls_;
    batches_.push_back(n);
    cv_.notify_all();
    cv_.wait(lock, [this] { return open_; });
    for (int i = 0; i < n; ++i) {
      for (size_t k = 0; k < kFutureFloats; ++k) {
        futures[i * kFutureFloats + k] = scenes[i * kSceneFloats] + 1.0f;
      }
    }
  }

 private:
  mutable std::mutex mu_;
  mutable std::condition_variable cv_;
  bool open_ = false;
  mutable int calls_ = 0;
  mutable std::vector<int> batches_;
};

std::shared_ptr<const ServedModel> Serve(std::shared_ptr<const Predictor> p, const char* name) {
  return std::make_shared<ServedModel>(ServedModel{
      name, "", absl::Now(),
      LoadedModel{p->architecture(), std::move(p), {}, name, Precision::kFp32, std::nullopt}});
}

struct Slot {
  std::vector<float> scene = std::vector<float>(kSceneFloats);
  std::vector<float> future = std::vector<float>(kFutureFloats);
  std::mutex mu;
  std::condition_variable cv;
  bool done = false;
  absl::Status status;
  JobTiming timing;
};

InferenceJob JobFor(std::shared_ptr<const ServedModel> model, Slot& slot, float value) {
  slot.scene[0] = value;
  InferenceJob job;
  job.model = std::move(model);
  job.scenes = slot.scene.data();
  job.futures = slot.future.data();
  job.n = 1;
  job.done = [&slot](const absl::Status& s, const JobTiming& t) {
    // Notified under the lock: the waiter may destroy the slot as soon as it sees done.
    std::lock_guard<std::mutex> lock(slot.mu);
    slot.done = true;
    slot.status = s;
    slot.timing = t;
    slot.cv.notify_all();
  };
  return job;
}

void WaitDone(Slot& slot) {
  std::unique_lock<std::mutex> lock(slot.mu);
  slot.cv.wait(lock, [&] { return slot.done; });
}

InferenceQueue::Options OneWorker(int max_batch = 64, int64_t max_queued = 1000) {
  InferenceQueue::Options o;
  o.workers = 1;
  o.max_batch = max_batch;
  o.max_queued_scenes = max_queued;
  return o;
}

TEST(InferenceQueueTest, QueuedCallsForTheSameWeightsShareOneForwardPass) {
  auto gate = std::make_shared<GatePredictor>();
  auto model = Serve(gate, "g");
  std::vector<int> observed;
  std::vector<int64_t> depths;
  std::mutex observed_mu;
  InferenceQueue queue(
      OneWorker(4),
      [&](int n) {
        std::lock_guard<std::mutex> lock(observed_mu);
        observed.push_back(n);
      },
      [&](int64_t queued) {
        std::lock_guard<std::mutex> lock(observed_mu);
        depths.push_back(queued);
      });
  std::vector<Slot> slots(7);
  ASSERT_TRUE(queue.Submit(JobFor(model, slots[0], 0)).ok());
  gate->WaitUntilEntered(1);  // the worker is busy with job 0
  for (int i = 1; i < 7; ++i) ASSERT_TRUE(queue.Submit(JobFor(model, slots[i], i)).ok());
  gate->Open();
  for (Slot& s : slots) WaitDone(s);
  for (int i = 0; i < 7; ++i) {
    EXPECT_TRUE(slots[i].status.ok());
    EXPECT_EQ(slots[i].future[kFutureFloats - 1], i + 1.0f) << "each job gets its own answer";
  }
  EXPECT_EQ(gate->batches(), (std::vector<int>{1, 4, 2})) << "batches of at most max_batch";
  EXPECT_EQ(slots[3].timing.batch_scenes, 4);
  queue.Stop();
  EXPECT_EQ(observed, (std::vector<int>{1, 4, 2}));
  EXPECT_EQ(depths, (std::vector<int64_t>{1, 0, 1, 2, 3, 4, 5, 6, 2, 0}))
      << "the depth follows every submit and every batch taken";
}

TEST(InferenceQueueTest, DifferentWeightsAreNeverMixedInABatch) {
  auto gate = std::make_shared<GatePredictor>();
  auto other = std::make_shared<GatePredictor>();
  other->Open();
  auto a = Serve(gate, "a");
  auto b = Serve(other, "b");
  InferenceQueue queue(OneWorker());
  std::vector<Slot> slots(5);
  ASSERT_TRUE(queue.Submit(JobFor(a, slots[0], 0)).ok());
  gate->WaitUntilEntered(1);
  ASSERT_TRUE(queue.Submit(JobFor(b, slots[1], 1)).ok());
  ASSERT_TRUE(queue.Submit(JobFor(a, slots[2], 2)).ok());
  ASSERT_TRUE(queue.Submit(JobFor(b, slots[3], 3)).ok());
  ASSERT_TRUE(queue.Submit(JobFor(a, slots[4], 4)).ok());
  gate->Open();
  for (Slot& s : slots) WaitDone(s);
  EXPECT_EQ(gate->batches(), (std::vector<int>{1, 2}));
  EXPECT_EQ(other->batches(), (std::vector<int>{2}));
}

TEST(InferenceQueueTest, ExpiredAndCancelledJobsGetNoWork) {
  auto gate = std::make_shared<GatePredictor>();
  auto model = Serve(gate, "g");
  InferenceQueue queue(OneWorker());
  std::vector<Slot> slots(4);
  ASSERT_TRUE(queue.Submit(JobFor(model, slots[0], 0)).ok());
  gate->WaitUntilEntered(1);
  InferenceJob expired = JobFor(model, slots[1], 1);
  expired.deadline = absl::Now() - absl::Milliseconds(1);
  ASSERT_TRUE(queue.Submit(std::move(expired)).ok());
  InferenceJob cancelled = JobFor(model, slots[2], 2);
  cancelled.cancelled = [] { return true; };
  ASSERT_TRUE(queue.Submit(std::move(cancelled)).ok());
  ASSERT_TRUE(queue.Submit(JobFor(model, slots[3], 3)).ok());
  gate->Open();
  for (Slot& s : slots) WaitDone(s);
  EXPECT_EQ(slots[1].status.code(), absl::StatusCode::kDeadlineExceeded);
  EXPECT_EQ(slots[2].status.code(), absl::StatusCode::kCancelled);
  EXPECT_TRUE(slots[3].status.ok());
  EXPECT_EQ(gate->batches(), (std::vector<int>{1, 1})) << "only the live job was computed";
}

TEST(InferenceQueueTest, AFullQueueShedsLoadAndStopFinishesWhatWasAccepted) {
  auto gate = std::make_shared<GatePredictor>();
  auto model = Serve(gate, "g");
  InferenceQueue queue(OneWorker(64, 3));
  std::vector<Slot> slots(5);
  ASSERT_TRUE(queue.Submit(JobFor(model, slots[0], 0)).ok());
  gate->WaitUntilEntered(1);
  for (int i = 1; i <= 3; ++i) ASSERT_TRUE(queue.Submit(JobFor(model, slots[i], i)).ok());
  EXPECT_EQ(queue.queued_scenes(), 3);
  absl::Status shed = queue.Submit(JobFor(model, slots[4], 4));
  EXPECT_EQ(shed.code(), absl::StatusCode::kResourceExhausted);
  std::thread stopper([&] { queue.Stop(); });
  gate->Open();
  stopper.join();
  for (int i = 0; i <= 3; ++i) {
    WaitDone(slots[i]);
    EXPECT_TRUE(slots[i].status.ok());
  }
  EXPECT_FALSE(slots[4].done);
  EXPECT_EQ(queue.Submit(JobFor(model, slots[4], 4)).code(), absl::StatusCode::kUnavailable);
}

TEST(InferenceQueueTest, AnIdleQueueComputesInlineJobsOnTheCallersThread) {
  auto gate = std::make_shared<GatePredictor>();
  gate->Open();
  auto model = Serve(gate, "g");
  InferenceQueue::Options options = OneWorker();
  options.inline_when_idle = true;
  InferenceQueue queue(options);
  Slot slot;
  std::thread::id ran_on;
  InferenceJob job = JobFor(model, slot, 4);
  job.may_run_inline = true;
  auto done = job.done;
  job.done = [&ran_on, done](const absl::Status& s, const JobTiming& t) {
    ran_on = std::this_thread::get_id();
    done(s, t);
  };
  ASSERT_TRUE(queue.Submit(std::move(job)).ok());
  EXPECT_TRUE(slot.done) << "finished inside Submit";
  EXPECT_EQ(ran_on, std::this_thread::get_id());
  EXPECT_EQ(slot.future[0], 5.0f);
}

// Many threads, real weights, two workers, a batching delay: every answer equals the direct one.
TEST(InferenceQueueTest, ConcurrentSubmittersGetTheDirectAnswers) {
  LoadedModel loaded =
      *LoadModelFromBytes(SerializeModel(InitParams(Architecture::kCnnLstm, 5), {}));
  auto model = std::make_shared<ServedModel>(ServedModel{"m", "", absl::Now(), loaded});
  InferenceQueue::Options options;
  options.workers = 2;
  options.max_batch = 8;
  options.max_delay = absl::Microseconds(200);
  InferenceQueue queue(options);
  std::atomic<int> wrong{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < 6; ++t) {
    threads.emplace_back([&, t] {
      for (int i = 0; i < 40; ++i) {
        Slot slot;
        std::vector<float> scene = CanaryScene();
        for (float& v : scene) v *= 1.0f + 0.01f * static_cast<float>(t * 40 + i);
        slot.scene = scene;
        InferenceJob job = JobFor(model, slot, scene[0]);
        ASSERT_TRUE(queue.Submit(std::move(job)).ok());
        WaitDone(slot);
        std::vector<float> direct(kFutureFloats);
        ASSERT_TRUE(loaded.predictor->Predict(scene, absl::MakeSpan(direct)).ok());
        for (size_t k = 0; k < kFutureFloats; ++k) {
          if (std::fabs(direct[k] - slot.future[k]) > 1e-3f * (1.0f + std::fabs(direct[k])))
            wrong++;
        }
      }
    });
  }
  for (std::thread& t : threads) t.join();
  EXPECT_EQ(wrong.load(), 0);
}

}  // namespace
}  // namespace trajpred::server
