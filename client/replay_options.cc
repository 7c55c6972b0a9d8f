#include "client/replay_options.h"

#include <string>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"

namespace trajpred::client {

absl::StatusOr<ReplayRate> ReplayRate::Parse(absl::string_view text) {
  ReplayRate rate;
  rate.text_ = std::string(text);
  if (text == "lockstep") {
    rate.lockstep_ = true;
    rate.speedup_ = 0;
  } else if (text == "max") {
    rate.speedup_ = 0;
  } else if (!absl::ConsumeSuffix(&text, "x") || !absl::SimpleAtod(text, &rate.speedup_) ||
             !(rate.speedup_ >= 0.001 && rate.speedup_ <= 1e6)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "--rate '", rate.text_, "' is not 1x, Nx (N from 0.001 to 1000000), max or lockstep"));
  }
  return rate;
}

absl::StatusOr<std::optional<FrameRange>> ParseFrameRange(absl::string_view text) {
  if (text.empty()) return std::nullopt;
  const std::vector<absl::string_view> ab = absl::StrSplit(text, '-');
  FrameRange range;
  if (ab.size() != 2 || !absl::SimpleAtoi(ab[0], &range.first) ||
      !absl::SimpleAtoi(ab[1], &range.last)) {
    return absl::InvalidArgumentError(absl::StrCat("--frames '", text, "' is not A-B with A <= B"));
  }
  return range;
}

absl::StatusOr<ProgressStyle> ParseProgress(absl::string_view text, bool terminal) {
  if (text == "off") return ProgressStyle::kNone;
  if (text == "on") return terminal ? ProgressStyle::kInPlace : ProgressStyle::kLines;
  if (text == "auto") return terminal ? ProgressStyle::kInPlace : ProgressStyle::kNone;
  return absl::InvalidArgumentError(absl::StrCat("--progress '", text, "' is not auto, on or off"));
}

absl::Status ReplayOptions::Validate() const {
  if (absl::Status s = input.Validate(); !s.ok()) return s;
  if (frames && frames->first > frames->last) {
    return absl::InvalidArgumentError(
        absl::StrCat("--frames '", frames->first, "-", frames->last, "' is not A-B with A <= B"));
  }
  if (reconnects < 0 || reconnects > 1000) {
    return absl::InvalidArgumentError(
        absl::StrCat("--reconnects must be between 0 and 1000, got ", reconnects));
  }
  if (sections < 1 || sections > 64) {
    return absl::InvalidArgumentError(
        absl::StrCat("--sections must be between 1 and 64, got ", sections));
  }
  if (!(halo_m >= 0 && halo_m <= 1e6)) {
    return absl::InvalidArgumentError(
        absl::StrCat("--halo_m must be between 0 and 1000000 metres, got ", halo_m));
  }
  if (shuffle_seed < -1) {
    return absl::InvalidArgumentError(
        absl::StrCat("--shuffle_seed must be -1 (random) or >= 0, got ", shuffle_seed));
  }
  return absl::OkStatus();
}

absl::Status ScoreOptions::Validate() const {
  if (predictions.empty()) return absl::InvalidArgumentError("--predictions FILE is required");
  return input.Validate();
}

}  // namespace trajpred::client
