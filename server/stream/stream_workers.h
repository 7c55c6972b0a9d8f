// The threads that turn a streamed frame into its scenes (the neighbour search, the resampled
// histories) and split it into inference jobs, so that none of that runs on a gRPC thread.
//
// FIFO and unbounded in tasks, but each stream has at most one frame in flight, so the queue
// holds at most one task per open stream. Thread-safe.
#ifndef TRAJPRED_SERVER_STREAM_STREAM_WORKERS_H_
#define TRAJPRED_SERVER_STREAM_STREAM_WORKERS_H_

#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace trajpred::server {

class StreamWorkers {
 public:
  explicit StreamWorkers(int threads);  // at least one thread
  ~StreamWorkers();                     // Stop()
  StreamWorkers(const StreamWorkers&) = delete;
  StreamWorkers& operator=(const StreamWorkers&) = delete;

  // Queues `task`; false (and `task` is not run) after Stop.
  bool Run(std::function<void()> task);

  // Runs every queued task, then joins the threads.
  void Stop();

 private:
  void Work();

  // std::mutex rather than absl::Mutex: Debian's Abseil is not built for TSan.
  std::mutex mu_;
  std::condition_variable wake_;
  std::deque<std::function<void()>> tasks_;  // guarded by mu_
  bool stopping_ = false;                    // guarded by mu_
  std::vector<std::thread> threads_;
};

}  // namespace trajpred::server

#endif  // TRAJPRED_SERVER_STREAM_STREAM_WORKERS_H_
