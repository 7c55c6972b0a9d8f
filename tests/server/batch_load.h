// Test support: callers sending BatchPredict(64) in a loop until stopped, counting what a load or
// drain test asserts on. A call that comes back OK with every result counts as ok; UNAVAILABLE
// saying the server is shutting down (a call the server's handler saw during the drain) as
// drained; any other UNAVAILABLE or CANCELLED (a call racing a shutdown that no handler saw) as
// not accepted; anything else as broken, its first status kept for the test's message.
#ifndef TRAJPRED_TESTS_SERVER_BATCH_LOAD_H_
#define TRAJPRED_TESTS_SERVER_BATCH_LOAD_H_

#include <atomic>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "trajpred/v1/trajpred.grpc.pb.h"

namespace trajpred::testing {

class BatchLoad {
 public:
  using StubFactory = std::function<std::unique_ptr<trajpred::v1::TrajectoryPredictor::Stub>()>;
  // Starts `callers` callers at once.
  explicit BatchLoad(StubFactory new_stub, int callers = 4);
  ~BatchLoad();  // Stop()

  // Waits until `calls` calls came back OK (unbounded: the test's own timeout bounds it).
  void WaitForOk(int calls) const;
  // Stops the callers and joins them.
  void Stop();

  int ok() const { return ok_.load(); }
  int drained() const { return drained_.load(); }
  int not_accepted() const { return not_accepted_.load(); }
  int broken() const { return broken_.load(); }
  // "CODE message" of the first broken call, or "".
  std::string first_broken() const;

 private:
  std::atomic<bool> stop_{false};
  std::atomic<int> ok_{0}, drained_{0}, not_accepted_{0}, broken_{0};
  mutable std::mutex mu_;
  std::string first_broken_;  // guarded by mu_
  std::vector<std::thread> callers_;
};

}  // namespace trajpred::testing

#endif  // TRAJPRED_TESTS_SERVER_BATCH_LOAD_H_
