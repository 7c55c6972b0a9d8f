// What `trajpred-client replay` and `score` do, as their flags say it. Every field is named after
// the flag that sets it, and Validate() names that flag ("--reconnects must be …"); the ranges
// below are what Validate() accepts. The flags whose text has a syntax (--rate, --frames,
// --progress) are parsed by the functions below, whose errors name the flag and its text.
#ifndef TRAJPRED_CLIENT_REPLAY_OPTIONS_H_
#define TRAJPRED_CLIENT_REPLAY_OPTIONS_H_

#include <cstdint>
#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "client/replay_input.h"
#include "client/replay_predictions.h"
#include "client/replay_progress.h"

namespace trajpred::client {

// How fast frames are sent: "1x" (real time), "Nx" (N times real time, N from 0.001 to 1000000,
// so that the send schedule of frame × 100 ms / N stays a representable time), "max" (as fast as
// the stream takes them) or "lockstep" (each frame once the previous one's result is read).
class ReplayRate {
 public:
  ReplayRate() = default;  // 1x
  static absl::StatusOr<ReplayRate> Parse(absl::string_view text);

  bool lockstep() const { return lockstep_; }
  // Times real time; 0 for max and lockstep.
  double speedup() const { return speedup_; }
  // As given, for the report.
  const std::string& text() const { return text_; }

 private:
  std::string text_ = "1x";
  bool lockstep_ = false;
  double speedup_ = 1;
};

// --frames A-B (A ≤ B is Validate()'s to check); "" is nullopt, the whole period.
absl::StatusOr<std::optional<FrameRange>> ParseFrameRange(absl::string_view text);

// --progress: on (a line rewritten in place on a terminal, new lines otherwise), off, or auto (on
// a terminal only: periodic lines would be interleaved with whatever a caller captures from a
// pipe). `terminal`: whether stderr is one.
absl::StatusOr<ProgressStyle> ParseProgress(absl::string_view text, bool terminal);

struct ReplayOptions {
  ReplayInput input;
  // Nullopt: every frame of the period; else first ≤ last, cut to the period's frames.
  std::optional<FrameRange> frames;
  ReplayRate rate;
  ProgressStyle progress = ProgressStyle::kNone;
  // --wire=packed: frames and results in the packed forms.
  bool packed = false;
  // Registry names on the server; empty model: the server's default, empty fallback_model: none.
  std::string model;
  std::string fallback_model;
  // Non-empty: a weights file the offline pipeline runs on the same frames, for comparison.
  std::string offline_model;
  // Non-empty: every prediction is written to this file, in out_format.
  std::string out;
  PredictionsFormat out_format = PredictionsFormat::kCsv;
  // Times a stream that ends UNAVAILABLE is reopened, 0–1000.
  int32_t reconnects = 5;
  // Sections of the corridor, 1–64, each on its own stream with a halo of halo_m ≥ 0 metres
  // (client/replay_sections.h).
  int32_t sections = 1;
  double halo_m = 200;
  // The order a list of replicas is tried in: from this seed, ≥ 0; -1: a random one.
  int64_t shuffle_seed = -1;

  // InvalidArgument naming the first flag out of range.
  absl::Status Validate() const;
};

struct ScoreOptions {
  // The file `replay --out` wrote; required.
  std::string predictions;
  ReplayInput input;

  // InvalidArgument naming the first flag missing or out of range.
  absl::Status Validate() const;
};

}  // namespace trajpred::client

#endif  // TRAJPRED_CLIENT_REPLAY_OPTIONS_H_
