#include "model/tracks/frame_index.h"

#include <algorithm>
#include <climits>

namespace trajpred {

FrameIndex::FrameIndex(const Recording& recording) : recording_(&recording) {
  if (recording.tracks.empty()) {
    offsets_ = {0};
    return;
  }
  int32_t lo = INT32_MAX;
  int32_t hi = INT32_MIN;
  for (const Track& t : recording.tracks) {
    lo = std::min(lo, t.first_frame);
    hi = std::max(hi, t.last_frame());
  }
  first_frame_ = lo;
  offsets_.assign(static_cast<size_t>(hi - lo) + 2, 0);
  for (const Track& t : recording.tracks) {
    for (int32_t f = t.first_frame; f <= t.last_frame(); ++f) ++offsets_[f - lo + 1];
  }
  for (size_t i = 1; i < offsets_.size(); ++i) offsets_[i] += offsets_[i - 1];
  states_.resize(offsets_.back());
  track_of_.resize(offsets_.back());
  std::vector<size_t> fill(offsets_.begin(), offsets_.end() - 1);
  // Tracks are sorted by vehicle id, so each frame's vehicles come out sorted by id.
  for (size_t k = 0; k < recording.tracks.size(); ++k) {
    const Track& t = recording.tracks[k];
    for (size_t i = 0; i < t.size; ++i) {
      const TrackRow& r = recording.rows[t.begin + i];
      const size_t at = fill[r.frame - lo]++;
      states_[at] = {r.vehicle_id, r.lane, r.x, r.y, r.preceding, r.following};
      track_of_[at] = static_cast<uint32_t>(k);
    }
  }
}

absl::Span<const VehicleState> FrameIndex::at(int32_t frame) const {
  if (frame < first_frame_ || frame - first_frame_ + 1 >= static_cast<int64_t>(offsets_.size())) {
    return {};
  }
  return absl::MakeConstSpan(states_.data() + Offset(frame), Offset(frame + 1) - Offset(frame));
}

const Track& FrameIndex::track(int32_t frame, int i) const {
  return recording_->tracks[track_of_[Offset(frame) + i]];
}

int FrameIndex::Find(int32_t frame, int32_t vehicle_id) const {
  absl::Span<const VehicleState> v = at(frame);
  auto it = std::lower_bound(v.begin(), v.end(), vehicle_id,
                             [](const VehicleState& s, int32_t id) { return s.id < id; });
  return it != v.end() && it->id == vehicle_id ? static_cast<int>(it - v.begin()) : -1;
}

}  // namespace trajpred
