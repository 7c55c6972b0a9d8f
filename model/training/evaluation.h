// The paper's metric: RMSE(t) = sqrt(mean over pieces of (x̂−x)² + (ŷ−y)²), in metres, at
// t = 1..5 s (future indices 1, 3, 5, 7, 9), over all test pieces and by lane-change phase.
//
// Phases, relative to the ego's lane-change frame c (PieceInfo::lane_change_frame) and the
// piece's current frame t, i.e. to where the crossing lies in the piece's 8 s window of 3 s
// history (t−30 … t) and 5 s future (t … t+50):
//   before: c > t + 50       the crossing is beyond the predicted horizon (lane keeping, so far)
//   during: t − 30 ≤ c ≤ t + 50   the crossing is inside the history or the predicted future
//   after:  c < t − 30       the crossing is older than the history (lane keeping again)
// Pieces without a lane change (every-vehicle datasets, c = −1) belong to no phase.
#ifndef TRAJPRED_MODEL_TRAINING_EVALUATION_H_
#define TRAJPRED_MODEL_TRAINING_EVALUATION_H_

#include <array>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "model/core/predictor.h"
#include "model/dataset/dataset.h"

namespace trajpred {

inline constexpr int kHorizons = 5;
inline constexpr int kHorizonIndex[kHorizons] = {1, 3, 5, 7, 9};  // 1, 2, 3, 4, 5 s

enum class Phase { kBefore = 0, kDuring = 1, kAfter = 2 };
inline constexpr int kPhases = 3;
const char* PhaseName(Phase phase);  // "before", "during", "after"
std::optional<Phase> PhaseOf(const PieceInfo& piece);

struct Rmse {
  int64_t pieces = 0;
  std::array<double, kHorizons> metres = {};  // NaN when pieces == 0
};

// RMSE of `predicted` (pieces × kFutureFloats, feet) against the dataset's futures, over the
// pieces listed in `indices` (predicted[k] belongs to dataset piece indices[k]).
Rmse RmseOf(const Dataset& data, const std::vector<size_t>& indices, const float* predicted);

struct Evaluation {
  Rmse all;
  std::array<Rmse, kPhases> by_phase;
  // By the pieces' number of present neighbours (0 to 8, PresentNeighbours of their slot mask,
  // all 8 without masks) and by the ego's lane (PieceInfo::lane; pieces whose lane is unknown,
  // 0, are in no lane).
  std::array<Rmse, kSlots> by_neighbours;
  std::map<int32_t, Rmse> by_lane;
};

// Indices of the pieces on one side of the split.
std::vector<size_t> PiecesOf(const Dataset& data, Split split);

// In both evaluations below, `masks` is empty (every slot of every piece present) or holds one
// slot mask per piece of `data` (scene_layout.h), handed to the predictor with each scene;
// InvalidArgument when its size is neither or a mask fails CheckSlotMasks.

// RMSE of `predictor` over the pieces listed in `indices`. InvalidArgument when it is empty.
absl::StatusOr<Rmse> EvaluatePieces(const Predictor& predictor, const Dataset& data,
                                    const std::vector<size_t>& indices,
                                    absl::Span<const SlotMask> masks = {});

// Predicts the pieces listed in `indices` with `predictor` and evaluates them, overall and by
// phase, present neighbours and lane. InvalidArgument when `indices` is empty.
absl::StatusOr<Evaluation> EvaluateBreakdown(const Predictor& predictor, const Dataset& data,
                                             const std::vector<size_t>& indices,
                                             absl::Span<const SlotMask> masks = {});

// EvaluateBreakdown over every piece of `split`. InvalidArgument when that side is empty.
absl::StatusOr<Evaluation> Evaluate(const Predictor& predictor, const Dataset& data, Split split,
                                    absl::Span<const SlotMask> masks = {});

// The RMSE over the union of disjoint piece sets, from each set's RMSE and count (NaN cells of
// empty sets contribute nothing): how k-fold results are pooled over folds.
Rmse PoolRmse(absl::Span<const Rmse> parts);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_TRAINING_EVALUATION_H_
