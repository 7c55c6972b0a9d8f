// What a replay has done so far, kept while it runs: frames sent, results read (predicted, frame
// errors, frames the server skipped) and each frame's latency from its send to its result. The
// end-of-replay report reads it, and it can print a progress line while the replay runs,
//   sent 120/533 frames, ETA 0:41, predicted 118 (22.6/s), skipped 0, latency p50 3.9 ms …
// (… p99 30.0 ms), to a terminal, rewritten in place (\r) every second and cut to the terminal's
// width, or to a pipe or a file as a new line every five seconds. The time left follows the send
// schedule of a finite rate, or else the send rate so far. A last line ("sent 533/533 frames,
// done in 0:53, …") is printed when the replay ends.
#ifndef TRAJPRED_CLIENT_REPLAY_PROGRESS_H_
#define TRAJPRED_CLIENT_REPLAY_PROGRESS_H_

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <cstdio>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "trajpred/v1/stream.pb.h"

namespace trajpred::client {

enum class ProgressStyle {
  kNone,     // no line, only the counts
  kInPlace,  // a terminal: one line rewritten every second
  kLines,    // a pipe or a file: a new line every five seconds
};

class ReplayProgress {
 public:
  // Frames `first_frame` … first_frame + total_frames − 1 are sent `speedup` times real time
  // (0: as fast as possible or in lockstep, so the time left is estimated from the send rate so
  // far). Starts the clock, and the printing thread unless `style` is kNone.
  ReplayProgress(std::FILE* out, ProgressStyle style, int64_t first_frame, int64_t total_frames,
                 double speedup);
  ~ReplayProgress();  // Finish()

  // Any thread. Frame `frame_id` is being written now.
  void Sent(int64_t frame_id);
  // Any thread. A result was read now.
  void Read(const trajpred::v1::FrameResult& result);
  // Stops the printing thread after its last line. Idempotent.
  void Finish();

  // Nearest-rank percentile (p in (0, 1]) of the latencies so far, ms; 0 before any result.
  double LatencyMs(double p) const;

 private:
  using Clock = std::chrono::steady_clock;

  void Run();
  std::string Line(bool done) const;  // with mu_ held

  std::FILE* const out_;
  const ProgressStyle style_;
  const int64_t first_frame_;
  const int64_t total_;
  const double speedup_;
  const Clock::time_point start_;

  mutable std::mutex mu_;
  std::condition_variable stop_cv_;
  bool stop_ = false;
  std::vector<Clock::time_point> sent_at_;
  int64_t sent_ = 0;
  int64_t results_ = 0;
  int64_t errors_ = 0;
  int64_t skipped_ = 0;
  std::vector<double> latency_ms_;
  std::thread printer_;
};

// For a replay that prints no progress line (--progress=auto off a terminal): how long the send
// schedule of `total_frames` at `speedup` times real time takes, as one line to print at the
// start ("replaying 1193 frames at 1x: about 1:59 (--progress=on prints progress)\n"), so that a
// replay at real time is not minutes of silence. "" for speedup 0 (max, lockstep: no schedule).
std::string ScheduleNotice(int64_t total_frames, double speedup, const std::string& rate_text);

}  // namespace trajpred::client

#endif  // TRAJPRED_CLIENT_REPLAY_PROGRESS_H_
