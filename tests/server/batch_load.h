// Test support: four callers sending BatchPredict(64) in a loop until stopped, counting what a
// drain test needs. A call that comes back OK with every result counts as ok; UNAVAILABLE or
// CANCELLED (a call racing the shutdown that no handler saw) as not accepted; anything else is
// a test failure, recorded as broken.
#ifndef TRAJPRED_TESTS_SERVER_BATCH_LOAD_H_
#define TRAJPRED_TESTS_SERVER_BATCH_LOAD_H_

#include <atomic>
#include <functional>
#include <memory>
#include <thread>
#include <vector>

#include "trajpred/v1/trajpred.grpc.pb.h"

namespace trajpred::testing {

class BatchLoad {
 public:
  using StubFactory = std::function<std::unique_ptr<trajpred::v1::TrajectoryPredictor::Stub>()>;
  // Starts the callers at once.
  explicit BatchLoad(StubFactory new_stub);
  ~BatchLoad();  // Stop()

  // Waits until `calls` calls came back OK (unbounded: the test's own timeout bounds it).
  void WaitForOk(int calls) const;
  // Stops the callers and joins them.
  void Stop();

  int ok() const { return ok_.load(); }
  int not_accepted() const { return not_accepted_.load(); }
  int broken() const { return broken_.load(); }

 private:
  std::atomic<bool> stop_{false};
  std::atomic<int> ok_{0}, not_accepted_{0}, broken_{0};
  std::vector<std::thread> callers_;
};

}  // namespace trajpred::testing

#endif  // TRAJPRED_TESTS_SERVER_BATCH_LOAD_H_
