#include "model/ngsim/pieces.h"

#include <algorithm>

namespace trajpred {

FrameIndex::FrameIndex(const NgsimRecording& recording) : recording_(&recording) {
  if (recording.tracks.empty()) {
    offsets_ = {0};
    return;
  }
  int32_t lo = INT32_MAX;
  int32_t hi = INT32_MIN;
  for (const NgsimTrack& t : recording.tracks) {
    lo = std::min(lo, t.first_frame);
    hi = std::max(hi, t.last_frame());
  }
  first_frame_ = lo;
  offsets_.assign(static_cast<size_t>(hi - lo) + 2, 0);
  for (const NgsimTrack& t : recording.tracks) {
    for (int32_t f = t.first_frame; f <= t.last_frame(); ++f) ++offsets_[f - lo + 1];
  }
  for (size_t i = 1; i < offsets_.size(); ++i) offsets_[i] += offsets_[i - 1];
  states_.resize(offsets_.back());
  track_of_.resize(offsets_.back());
  std::vector<size_t> fill(offsets_.begin(), offsets_.end() - 1);
  // Tracks are sorted by vehicle id, so each frame's vehicles come out sorted by id.
  for (size_t k = 0; k < recording.tracks.size(); ++k) {
    const NgsimTrack& t = recording.tracks[k];
    for (size_t i = 0; i < t.size; ++i) {
      const NgsimRow& r = recording.rows[t.begin + i];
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

const NgsimTrack& FrameIndex::track(int32_t frame, int i) const {
  return recording_->tracks[track_of_[Offset(frame) + i]];
}

int FrameIndex::Find(int32_t frame, int32_t vehicle_id) const {
  absl::Span<const VehicleState> v = at(frame);
  auto it = std::lower_bound(v.begin(), v.end(), vehicle_id,
                             [](const VehicleState& s, int32_t id) { return s.id < id; });
  return it != v.end() && it->id == vehicle_id ? static_cast<int>(it - v.begin()) : -1;
}

PieceStats& PieceStats::operator+=(const PieceStats& o) {
  candidates += o.candidates;
  outside_frames += o.outside_frames;
  ego_history_short += o.ego_history_short;
  ego_future_short += o.ego_future_short;
  ego_lane_not_in_set += o.ego_lane_not_in_set;
  neighbour_missing += o.neighbour_missing;
  neighbour_history_short += o.neighbour_history_short;
  kept += o.kept;
  compared += o.compared;
  any_slot_differs += o.any_slot_differs;
  for (int s = 0; s < kSlots; ++s) slot_differs[s] += o.slot_differs[s];
  return *this;
}

namespace {

// Checks one candidate; on success appends its piece to `out`.
void TryPiece(const NgsimRecording& rec, const FrameIndex& frames, const Ego& ego, int32_t t,
              const PieceOptions& options, uint32_t source, int32_t period, Dataset* out,
              PieceStats* stats, int64_t* kept) {
  const NgsimTrack& track = *ego.track;
  ++stats->candidates;
  if (t < options.first_frame || t > options.last_frame) {
    ++stats->outside_frames;
    return;
  }
  if (t - kHistoryFrames < track.first_frame) {
    ++stats->ego_history_short;
    return;
  }
  if (t + kFutureFrames > track.last_frame()) {
    ++stats->ego_future_short;
    return;
  }
  const NgsimRow& now = rec.row(track, t);
  if (options.egos == EgoMode::kEveryVehicle && !options.lanes.count(now.lane)) {
    ++stats->ego_lane_not_in_set;
    return;
  }
  absl::Span<const VehicleState> frame = frames.at(t);
  const int ego_index = frames.Find(t, track.vehicle_id);
  const Neighbours geometric = FindNeighboursAt(frame, ego_index, NeighbourMode::kGeometric);
  const Neighbours columns = FindNeighboursAt(frame, ego_index, NeighbourMode::kColumns);
  ++stats->compared;
  bool differs = false;
  for (int s = 0; s < kSlots; ++s) {
    if (geometric.ids[s] != columns.ids[s]) {
      ++stats->slot_differs[s];
      differs = true;
    }
  }
  stats->any_slot_differs += differs;
  const Neighbours& n = options.neighbours == NeighbourMode::kGeometric ? geometric : columns;
  if (!n.complete()) {
    ++stats->neighbour_missing;
    return;
  }
  const NgsimTrack* slot_tracks[kSlots];
  for (int s = 0; s < kSlots; ++s) {
    slot_tracks[s] = &frames.track(t, n.index[s]);
    if (t - kHistoryFrames < slot_tracks[s]->first_frame) {
      ++stats->neighbour_history_short;
      return;
    }
  }
  ++stats->kept;
  ++*kept;
  PieceInfo info;
  info.source = source;
  info.period = period;
  info.vehicle_id = track.vehicle_id;
  info.frame = t;
  info.lane_change_frame = ego.lane_change_frame;
  for (int s = 0; s < kSlots; ++s) info.neighbour_ids[s] = n.ids[s];
  out->pieces.push_back(info);
  const size_t scene_at = out->scenes.size();
  out->scenes.resize(scene_at + kSceneFloats);
  float* scene = out->scenes.data() + scene_at;
  for (int s = 0; s < kSlots; ++s) {
    for (int k = 0; k < kHistoryPoints; ++k) {
      const NgsimRow& r = rec.row(*slot_tracks[s], t - kHistoryFrames + kHistoryStepFrames * k);
      scene[SceneIndex(s, k, 0)] = static_cast<float>(r.x - now.x);
      scene[SceneIndex(s, k, 1)] = static_cast<float>(r.y - now.y);
    }
  }
  for (int k = 0; k < kFuturePoints; ++k) {
    const NgsimRow& r = rec.row(track, t + kFutureStepFrames * (k + 1));
    out->futures.push_back(static_cast<float>(r.x - now.x));
    out->futures.push_back(static_cast<float>(r.y - now.y));
  }
}

}  // namespace

void ExtractPieces(const NgsimRecording& recording, const FrameIndex& frames,
                   absl::Span<const Ego> egos, const PieceOptions& options, uint32_t source,
                   int32_t period, Dataset* out, PieceStats* stats,
                   std::vector<int64_t>* pieces_per_ego) {
  for (const Ego& ego : egos) {
    int64_t kept = 0;
    if (options.egos == EgoMode::kLaneChange) {
      for (int32_t t = ego.lane_change_frame - options.half_window_frames;
           t < ego.lane_change_frame + options.half_window_frames; ++t) {
        TryPiece(recording, frames, ego, t, options, source, period, out, stats, &kept);
      }
    } else {
      const int32_t stride = std::max(options.stride, 1);
      for (int32_t t = ego.track->first_frame + kHistoryFrames;
           t + kFutureFrames <= ego.track->last_frame(); t += stride) {
        TryPiece(recording, frames, ego, t, options, source, period, out, stats, &kept);
      }
    }
    if (pieces_per_ego != nullptr) pieces_per_ego->push_back(kept);
  }
}

}  // namespace trajpred
