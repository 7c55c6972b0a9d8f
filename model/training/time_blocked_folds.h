// Time-blocked folds: a cross-validation split with no channel between training and test pieces.
// The vehicle folds (vehicle_folds.h) keep a test ego out of training as an ego, but its track
// is still there as a neighbour's history in the pieces of the vehicles around it, over the very
// seconds it is tested on. Here each recording's timeline (source, period) is cut into K
// contiguous blocks of the pieces' current frames, balanced in pieces (pieces of one frame stay
// in one block); fold k tests block k of every timeline and trains on the other pieces except
//   - every piece whose window (history and future) comes closer than a gap to the test
//     pieces' windows in the same timeline: no frame of a test window, or of the gap around
//     it, is in any training piece, as ego or as neighbour;
//   - every piece whose ego, or a neighbour in its slots, is one of the block's egos (the
//     vehicle's other seconds, beyond the gap).
// Every piece is tested exactly once.
#ifndef TRAJPRED_MODEL_TRAINING_TIME_BLOCKED_FOLDS_H_
#define TRAJPRED_MODEL_TRAINING_TIME_BLOCKED_FOLDS_H_

#include <cstdint>
#include <vector>

#include "absl/status/statusor.h"
#include "model/dataset/dataset.h"

namespace trajpred {

struct TimeBlockOptions {
  int folds = 5;
  // A piece's window around its current frame t: frames t − history … t + future (10 Hz).
  int32_t history_frames = 30;
  int32_t future_frames = 50;
  // The least number of frames between the end of a training window and the start of a test
  // window, or the other way round: by default the 8 s of a piece.
  int32_t gap_frames = 80;
};

struct TimeBlockedFold {
  std::vector<size_t> test;   // the block's pieces, in the order of the indices
  std::vector<size_t> train;  // the pieces that may be fitted on, in the order of the indices
  size_t dropped_by_gap = 0;  // pieces outside the block within the gap of its windows
  // Pieces beyond the gap dropped for having one of the block's egos as ego or neighbour.
  size_t dropped_by_vehicle = 0;
};

// The folds of the pieces listed in `indices`. InvalidArgument when folds < 2, the frames are
// negative, or some block would hold no piece (fewer distinct current frames than folds).
absl::StatusOr<std::vector<TimeBlockedFold>> TimeBlockedFolds(const Dataset& data,
                                                              const std::vector<size_t>& indices,
                                                              const TimeBlockOptions& options);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_TRAINING_TIME_BLOCKED_FOLDS_H_
