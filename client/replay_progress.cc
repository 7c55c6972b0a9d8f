#include "client/replay_progress.h"

#include <sys/ioctl.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>

#include "absl/strings/str_format.h"
#include "client/replay_frames.h"

namespace trajpred::client {
namespace {

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  const size_t rank = std::clamp<size_t>(
      static_cast<size_t>(std::ceil(p * static_cast<double>(v.size()))), 1, v.size());
  std::nth_element(v.begin(), v.begin() + (rank - 1), v.end());
  return v[rank - 1];
}

std::string MinutesSeconds(double s) {
  const int64_t whole = static_cast<int64_t>(std::llround(std::max(0.0, s)));
  return absl::StrFormat("%d:%02d", whole / 60, whole % 60);
}

// The send schedule of a finite rate: the last frame goes out (total − 1) frame periods /
// speedup after the start.
double ScheduleSeconds(int64_t total, double speedup) {
  return static_cast<double>(std::max<int64_t>(total - 1, 0)) * static_cast<double>(kNgsimFrameUs) /
         1e6 / speedup;
}

}  // namespace

ReplayProgress::ReplayProgress(std::FILE* out, ProgressStyle style, int64_t first_frame,
                               int64_t total_frames, double speedup)
    : out_(out),
      style_(style),
      first_frame_(first_frame),
      total_(total_frames),
      speedup_(speedup),
      start_(Clock::now()),
      sent_at_(total_frames) {
  if (style_ != ProgressStyle::kNone) printer_ = std::thread([this] { Run(); });
}

ReplayProgress::~ReplayProgress() { Finish(); }

void ReplayProgress::Sent(int64_t frame_id) {
  const Clock::time_point now = Clock::now();
  std::lock_guard<std::mutex> lock(mu_);
  const int64_t i = frame_id - first_frame_;
  if (i >= 0 && i < total_) sent_at_[i] = now;
  ++sent_;
}

void ReplayProgress::Read(const trajpred::v1::FrameResult& result) {
  const Clock::time_point now = Clock::now();
  std::lock_guard<std::mutex> lock(mu_);
  ++results_;
  if (result.has_error()) ++errors_;
  skipped_ += result.skipped_frames();
  const int64_t i = result.frame_id() - first_frame_;
  if (i >= 0 && i < total_) {
    latency_ms_.push_back(std::chrono::duration<double, std::milli>(now - sent_at_[i]).count());
  }
}

void ReplayProgress::Finish() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_ = true;
  }
  stop_cv_.notify_all();
  if (printer_.joinable()) printer_.join();
}

double ReplayProgress::LatencyMs(double p) const {
  std::lock_guard<std::mutex> lock(mu_);
  return Percentile(latency_ms_, p);
}

void ReplayProgress::Run() {
  const auto interval =
      style_ == ProgressStyle::kInPlace ? std::chrono::seconds(1) : std::chrono::seconds(5);
  const char* const begin = style_ == ProgressStyle::kInPlace ? "\r" : "";
  // In place, the rest of a longer previous line is erased (ANSI "erase to end of line").
  const char* const end = style_ == ProgressStyle::kInPlace ? "\033[K" : "\n";
  std::unique_lock<std::mutex> lock(mu_);
  for (Clock::time_point next = start_ + interval;; next += interval) {
    const bool stopped = stop_cv_.wait_until(lock, next, [this] { return stop_; });
    std::string line = Line(stopped);
    // A line longer than the terminal would wrap, and \r would then rewrite only its last part.
    winsize size = {};
    if (style_ == ProgressStyle::kInPlace && ioctl(fileno(out_), TIOCGWINSZ, &size) == 0 &&
        size.ws_col > 1 && line.size() >= size.ws_col) {
      line.resize(size.ws_col - 1);
    }
    std::fprintf(out_, "%s%s%s%s", begin, line.c_str(), end,
                 stopped && style_ == ProgressStyle::kInPlace ? "\n" : "");
    std::fflush(out_);
    if (stopped) return;
  }
}

std::string ReplayProgress::Line(bool done) const {
  const double elapsed = std::chrono::duration<double>(Clock::now() - start_).count();
  std::string line = absl::StrFormat("sent %d/%d frames", sent_, total_);
  // The time left comes first: a narrow terminal cuts the line's end.
  if (done) {
    absl::StrAppend(&line, ", done in ", MinutesSeconds(elapsed));
  } else if (speedup_ > 0) {
    absl::StrAppend(&line, ", ETA ", MinutesSeconds(ScheduleSeconds(total_, speedup_) - elapsed));
  } else if (sent_ > 0) {
    const double left = static_cast<double>(total_ - sent_) * elapsed / static_cast<double>(sent_);
    absl::StrAppend(&line, ", ETA ", MinutesSeconds(left));
  }
  const int64_t predicted = results_ - errors_;
  absl::StrAppendFormat(&line, ", predicted %d (%.1f/s), skipped %d", predicted,
                        elapsed > 0 ? static_cast<double>(predicted) / elapsed : 0.0, skipped_);
  if (errors_ > 0) absl::StrAppendFormat(&line, ", frame errors %d", errors_);
  absl::StrAppendFormat(&line, ", latency p50 %.1f ms p99 %.1f ms", Percentile(latency_ms_, 0.5),
                        Percentile(latency_ms_, 0.99));
  return line;
}

std::string ScheduleNotice(int64_t total_frames, double speedup, const std::string& rate_text) {
  if (speedup <= 0) return "";
  return absl::StrFormat("replaying %d frames at %s: about %s (--progress=on prints progress)\n",
                         total_frames, rate_text,
                         MinutesSeconds(ScheduleSeconds(total_frames, speedup)));
}

}  // namespace trajpred::client
