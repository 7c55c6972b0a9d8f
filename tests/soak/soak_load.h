// The soak's clients, all at once until the drain: closed-loop Predict and BatchPredict callers
// (each on its own connection), SceneStream streams replaying frames at a fixed rate (one call
// per pass over the frames, so stream set-up and tear-down repeat), and short-lived clients that
// open a new connection, make a few calls — some cancelled on purpose, some abandoning a stream
// — and go. Every outcome goes to a Tally; an answer from weights other than the valid files is
// a failure too.
#ifndef TRAJPRED_TESTS_SOAK_SOAK_LOAD_H_
#define TRAJPRED_TESTS_SOAK_SOAK_LOAD_H_

#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "absl/time/time.h"
#include "grpcpp/grpcpp.h"
#include "tests/soak/soak_frames.h"
#include "tests/soak/soak_tally.h"

namespace trajpred::soak {

struct LoadOptions {
  std::string target;  // 127.0.0.1:PORT
  int predict_callers = 4;
  int batch_callers = 2;
  int batch_scenes = 32;
  int streams = 4;
  double stream_fps = 25;                                   // frames sent per second per stream
  absl::Duration churn_interval = absl::Milliseconds(100);  // a new short-lived client each
  absl::Duration call_timeout = absl::Seconds(30);          // the deadline of every unary call
  const ReplayFrames* frames = nullptr;                     // outlives the Load
  std::set<std::string> versions;                           // SHA-256 of every valid weights file
};

// Progress counters, readable while the load runs.
struct LoadCounters {
  std::atomic<int64_t> frames_sent{0};
  std::atomic<int64_t> frames_answered{0};  // results with predictions or incomplete vehicles
  std::atomic<int64_t> frames_skipped{0};   // reported by the server as skipped
  std::atomic<int64_t> stream_passes{0};    // StreamScene calls finished
  std::atomic<int64_t> churn_clients{0};
};

class Load {
 public:
  Load(LoadOptions options, Tally* tally);
  ~Load();  // Drain() and Join()
  Load(const Load&) = delete;
  Load& operator=(const Load&) = delete;

  void Start();
  // Ends the short-lived clients (waiting for the one in progress). Called before SIGTERM: a
  // call on a connection made at the instant of SIGTERM can end CANCELLED in gRPC's own
  // shutdown, which says nothing about leaks; the long-lived callers and streams run into the
  // drain.
  void StopChurn();
  // From now on calls ending UNAVAILABLE are allowed (call it just before SIGTERM), and nobody
  // starts a new call; streams half-close.
  void Drain();
  // Waits for every client to end (each is bounded by its deadline).
  void Join();

  const LoadCounters& counters() const { return counters_; }

 private:
  void PredictCaller(int index);
  void BatchCaller(int index);
  void Streamer(int index);
  void Churner();
  // One pass of the frames over one StreamScene call.
  void StreamPass(int index, const std::shared_ptr<grpc::Channel>& channel);
  void ChurnClient(int64_t n);
  CallContext Context(bool cancelled_by_us = false) const;
  // Sleeps until `until` or the drain, whichever comes first; false on the drain.
  bool SleepUntil(std::chrono::steady_clock::time_point until) const;
  void CheckVersion(const char* kind, const std::string& version);

  const LoadOptions options_;
  Tally* const tally_;
  LoadCounters counters_;
  std::atomic<bool> draining_{false};
  std::atomic<bool> churn_stopped_{false};
  std::vector<std::thread> threads_;
  std::thread churner_;
};

}  // namespace trajpred::soak

#endif  // TRAJPRED_TESTS_SOAK_SOAK_LOAD_H_
