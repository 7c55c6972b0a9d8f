#include "model/dataset/pieces.h"

#include <algorithm>

namespace trajpred {

PieceStats& PieceStats::operator+=(const PieceStats& o) {
  candidates += o.candidates;
  outside_frames += o.outside_frames;
  ego_history_short += o.ego_history_short;
  ego_future_short += o.ego_future_short;
  ego_lane_not_in_set += o.ego_lane_not_in_set;
  neighbour_missing += o.neighbour_missing;
  neighbour_history_short += o.neighbour_history_short;
  kept += o.kept;
  for (int k = 0; k < kSlots; ++k) kept_by_present[k] += o.kept_by_present[k];
  short_history_slots += o.short_history_slots;
  compared += o.compared;
  any_slot_differs += o.any_slot_differs;
  for (int s = 0; s < kSlots; ++s) slot_differs[s] += o.slot_differs[s];
  return *this;
}

namespace {

static_assert(kNoNeighbourId == kNoVehicle, "the dataset records the search's empty slots as is");

// Checks one candidate; on success appends its piece to `out`.
void TryPiece(const Recording& rec, const FrameIndex& frames, const Ego& ego, int32_t t,
              const PieceOptions& options, uint32_t source, int32_t period, Dataset* out,
              PieceStats* stats, int64_t* kept) {
  const Track& track = *ego.track;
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
  const TrackRow& now = rec.row(track, t);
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
  if (kSlots - 1 - n.missing() < options.min_neighbours) {
    ++stats->neighbour_missing;
    return;
  }
  const Track* slot_tracks[kSlots] = {};
  SlotMask slots = 0;
  int64_t short_history = 0;
  for (int s = 0; s < kSlots; ++s) {
    if (n.index[s] == kNoVehicle) continue;
    const Track* slot_track = &frames.track(t, n.index[s]);
    if (t - kHistoryFrames < slot_track->first_frame) {
      ++short_history;
      continue;
    }
    slot_tracks[s] = slot_track;
    slots |= SlotBit(s);
  }
  const int present = PresentNeighbours(slots);
  if (present < options.min_neighbours) {
    ++stats->neighbour_history_short;
    return;
  }
  ++stats->kept;
  ++stats->kept_by_present[present];
  stats->short_history_slots += short_history;
  ++*kept;
  PieceInfo info;
  info.source = source;
  info.period = period;
  info.vehicle_id = track.vehicle_id;
  info.frame = t;
  info.lane_change_frame = ego.lane_change_frame;
  for (int s = 0; s < kSlots; ++s) info.neighbour_ids[s] = n.ids[s];
  info.slots = slots;
  info.lane = now.lane;
  out->pieces.push_back(info);
  const size_t scene_at = out->scenes.size();
  out->scenes.resize(scene_at + kSceneFloats, 0.0f);
  float* scene = out->scenes.data() + scene_at;
  for (int s = 0; s < kSlots; ++s) {
    if (slot_tracks[s] == nullptr) continue;
    for (int k = 0; k < kHistoryPoints; ++k) {
      const TrackRow& r = rec.row(*slot_tracks[s], t - kHistoryFrames + kHistoryStepFrames * k);
      scene[SceneIndex(s, k, 0)] = static_cast<float>(r.x - now.x);
      scene[SceneIndex(s, k, 1)] = static_cast<float>(r.y - now.y);
    }
  }
  for (int k = 0; k < kFuturePoints; ++k) {
    const TrackRow& r = rec.row(track, t + kFutureStepFrames * (k + 1));
    out->futures.push_back(static_cast<float>(r.x - now.x));
    out->futures.push_back(static_cast<float>(r.y - now.y));
  }
}

}  // namespace

void ExtractPieces(const Recording& recording, const FrameIndex& frames, absl::Span<const Ego> egos,
                   const PieceOptions& options, uint32_t source, int32_t period, Dataset* out,
                   PieceStats* stats, std::vector<int64_t>* pieces_per_ego) {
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
