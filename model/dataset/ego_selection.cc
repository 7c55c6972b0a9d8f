#include "model/dataset/ego_selection.h"

#include <algorithm>

namespace trajpred {

const std::array<const char*, kFunnelSteps> kFunnelStepNames = {
    "vehicles",           "lanes_in_set",        "one_lane_change",
    "longer_than_1000ft", "change_y_300_1900ft", "divergence_over_10ft"};

Funnel& Funnel::operator+=(const Funnel& other) {
  for (int i = 0; i < kFunnelSteps; ++i) passed[i] += other.passed[i];
  return *this;
}

std::vector<int32_t> LaneChangeFrames(const Recording& recording, const Track& track) {
  std::vector<int32_t> changes;
  for (size_t i = 1; i < track.size; ++i) {
    const TrackRow& a = recording.rows[track.begin + i - 1];
    const TrackRow& b = recording.rows[track.begin + i];
    if (a.lane != b.lane) changes.push_back(b.frame);
  }
  return changes;
}

std::vector<Ego> SelectLaneChangeEgos(const Recording& recording, const EgoCriteria& criteria,
                                      Funnel* funnel) {
  std::vector<Ego> egos;
  for (const Track& track : recording.tracks) {
    ++funnel->passed[0];
    const TrackRow* rows = recording.rows.data() + track.begin;
    const bool lanes_ok = std::all_of(rows, rows + track.size, [&](const TrackRow& r) {
      return criteria.lanes.count(r.lane) > 0;
    });
    if (!lanes_ok) continue;
    ++funnel->passed[1];
    const std::vector<int32_t> changes = LaneChangeFrames(recording, track);
    if (changes.size() != 1) continue;
    ++funnel->passed[2];
    if (!(rows[track.size - 1].y - rows[0].y > criteria.min_length_ft)) continue;
    ++funnel->passed[3];
    const int32_t change = changes[0];
    const double change_y = recording.row(track, change).y;
    if (change_y < criteria.change_y_min_ft || change_y > criteria.change_y_max_ft) continue;
    ++funnel->passed[4];
    const int32_t from =
        std::max(track.first_frame, change - criteria.divergence_half_window_frames);
    const int32_t to =
        std::min(track.last_frame(), change + criteria.divergence_half_window_frames);
    double lo = recording.row(track, from).x;
    double hi = lo;
    for (int32_t f = from; f <= to; ++f) {
      lo = std::min(lo, recording.row(track, f).x);
      hi = std::max(hi, recording.row(track, f).x);
    }
    if (!(hi - lo > criteria.min_divergence_ft)) continue;
    ++funnel->passed[5];
    egos.push_back({&track, change});
  }
  return egos;
}

}  // namespace trajpred
