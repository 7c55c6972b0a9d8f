#include "client/replay_rmse.h"

#include <cmath>
#include <limits>

#include "absl/strings/str_format.h"
#include "model/core/scene_layout.h"
#include "model/dataset/pieces.h"

namespace trajpred::client {

const char kRmseTableHeader[] =
    "RMSE (m) against the file's own future (predictions whose 5 s future is in the file):\n"
    "| predictions | n | 1 s | 2 s | 3 s | 4 s | 5 s |\n|---|---|---|---|---|---|---|\n";

bool HorizonRmse::Add(const Recording& rec, int64_t vehicle, int64_t frame,
                      absl::Span<const double> xy) {
  // Ids and frames from a file may be anything; out of int32 range they match no track.
  if (xy.size() != kFutureFloats || vehicle < std::numeric_limits<int32_t>::min() ||
      vehicle > std::numeric_limits<int32_t>::max() ||
      frame < std::numeric_limits<int32_t>::min() ||
      frame > std::numeric_limits<int32_t>::max() - kFutureFrames) {
    return false;
  }
  const Track* t = rec.FindTrack(static_cast<int32_t>(vehicle));
  const int32_t f = static_cast<int32_t>(frame);
  if (t == nullptr || !t->has_frame(f) || !t->has_frame(f + kFutureFrames)) return false;
  ++n_;
  for (int h = 0; h < 5; ++h) {
    const int k = 2 * h + 1;
    const TrackRow& r = rec.row(*t, f + kFutureStepFrames * (k + 1));
    const double dx = xy[2 * k] - r.x * kMetresPerFoot;
    const double dy = xy[2 * k + 1] - r.y * kMetresPerFoot;
    sum_[h] += dx * dx + dy * dy;
  }
  return true;
}

void HorizonRmse::AddPiece(const float* future, const float* truth) {
  ++n_;
  for (int h = 0; h < 5; ++h) {
    const int k = 2 * h + 1;
    const double dx = (future[FutureIndex(k, 0)] - truth[FutureIndex(k, 0)]) * kMetresPerFoot;
    const double dy = (future[FutureIndex(k, 1)] - truth[FutureIndex(k, 1)]) * kMetresPerFoot;
    sum_[h] += dx * dx + dy * dy;
  }
}

std::string HorizonRmse::Row(absl::string_view who) const {
  std::string row = absl::StrFormat("| %s | %d |", who, n_);
  for (double s : sum_) {
    absl::StrAppendFormat(&row, " %.4f |", n_ ? std::sqrt(s / static_cast<double>(n_)) : NAN);
  }
  return row;
}

}  // namespace trajpred::client
