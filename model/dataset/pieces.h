// Pieces of docs/MODEL.md: for an ego at a current frame t, the ego-centred 3 s histories (frames
// t−30, t−28, …, t) of the nine slot vehicles and the ego's 5 s future (t+5, …, t+50).
//
// Candidates: in the lane-change mode, t from 13 s before to 13 s after the ego's change
// (c−130 ≤ t < c+130, 260 frames); in the every-vehicle mode, every `stride`-th frame of every
// track from its 31st frame (the first with a full history) while the full future remains. A
// candidate is kept when t is inside the frame bounds, the ego has its full history and future, and
// at least `min_neighbours` of the eight neighbour slots (docs/MODEL.md, see
// model/scene/neighbours.h) hold a vehicle with its full history. A slot with no vehicle, or with
// one whose history is shorter than 3 s, is empty: its mask bit is clear and its scene values are
// zero (docs/MODEL.md, "Empty slots"). The default, 8, is the paper's: every neighbour present
// with its full history. The first failing check is counted, so the stats explain every dropped
// candidate.
#ifndef TRAJPRED_MODEL_DATASET_PIECES_H_
#define TRAJPRED_MODEL_DATASET_PIECES_H_

#include <array>
#include <climits>
#include <cstdint>
#include <set>
#include <vector>

#include "absl/types/span.h"
#include "model/dataset/dataset.h"
#include "model/dataset/ego_selection.h"
#include "model/scene/neighbours.h"
#include "model/tracks/frame_index.h"
#include "model/tracks/track.h"

namespace trajpred {

inline constexpr int32_t kHistoryFrames = 30;  // 3 s at 10 Hz
inline constexpr int32_t kHistoryStepFrames = 2;
inline constexpr int32_t kFutureFrames = 50;  // 5 s
inline constexpr int32_t kFutureStepFrames = 5;

enum class EgoMode { kLaneChange, kEveryVehicle };

struct PieceOptions {
  EgoMode egos = EgoMode::kLaneChange;
  int32_t first_frame = INT32_MIN;  // bounds on the current frame t, inclusive
  int32_t last_frame = INT32_MAX;
  int32_t stride = 1;                // every-vehicle mode
  int32_t half_window_frames = 130;  // lane-change mode: 13 s
  NeighbourMode neighbours = NeighbourMode::kGeometric;
  std::set<int32_t> lanes = {1, 2, 3, 4};  // every-vehicle mode: the ego's lane at t
  int min_neighbours = 8;                  // 0 to 8
};

struct PieceStats {
  int64_t candidates = 0;
  int64_t outside_frames = 0;
  int64_t ego_history_short = 0;
  int64_t ego_future_short = 0;
  int64_t ego_lane_not_in_set = 0;
  int64_t neighbour_missing = 0;        // fewer than min_neighbours slots hold a vehicle
  int64_t neighbour_history_short = 0;  // enough vehicles, but not enough with a 3 s history
  int64_t kept = 0;
  // The kept pieces by their number of present neighbours (0 to 8), and how many of their empty
  // slots hold a vehicle whose history is shorter than 3 s.
  std::array<int64_t, kSlots> kept_by_present = {};
  int64_t short_history_slots = 0;
  // Geometric vs NGSIM-column neighbours, over the candidates that reach the neighbour search:
  // how many were compared, in how many some slot differs, and per slot how often it differs.
  int64_t compared = 0;
  int64_t any_slot_differs = 0;
  std::array<int64_t, kSlots> slot_differs = {};
  PieceStats& operator+=(const PieceStats& other);
};

// Appends the kept pieces of `egos` (split left at kTrain) to `out`; `pieces_per_ego` (if not
// null) receives one count per ego. Every-vehicle mode ignores the egos' lane change frames.
void ExtractPieces(const Recording& recording, const FrameIndex& frames, absl::Span<const Ego> egos,
                   const PieceOptions& options, uint32_t source, int32_t period, Dataset* out,
                   PieceStats* stats, std::vector<int64_t>* pieces_per_ego);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_DATASET_PIECES_H_
