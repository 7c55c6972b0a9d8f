// Whole-vehicle partitions of a dataset's pieces, for estimates on traffic a model has not seen:
// an ego (source, period, vehicle id) is never on both sides. Both are seeded (Fisher–Yates on
// std::mt19937_64 over the egos in a fixed order), so a seed gives the same partition on every
// platform.
#ifndef TRAJPRED_MODEL_TRAINING_VEHICLE_FOLDS_H_
#define TRAJPRED_MODEL_TRAINING_VEHICLE_FOLDS_H_

#include <cstdint>
#include <vector>

#include "absl/status/statusor.h"
#include "model/dataset/dataset.h"

namespace trajpred {

// The fold (0 … folds−1) of each piece listed in `indices` (result[k] is that of indices[k]):
// the egos shuffled, each given to the fold with the fewest pieces so far (the lowest such
// fold on a tie), so the folds are balanced in pieces and each holds at least one ego.
// InvalidArgument when folds < 2 or there are fewer egos than folds.
absl::StatusOr<std::vector<int>> VehicleFolds(const Dataset& data,
                                              const std::vector<size_t>& indices, int folds,
                                              uint64_t seed);

// Splits `indices` into {kept, held out}: egos shuffled, whole egos held out until at least
// round(fraction × indices.size()) pieces are, both in the order of `indices`. InvalidArgument
// when fraction is not in (0, 1) or nothing would be left on one side.
struct VehicleHoldOut {
  std::vector<size_t> kept;
  std::vector<size_t> held_out;
};
absl::StatusOr<VehicleHoldOut> HoldOutVehicles(const Dataset& data,
                                               const std::vector<size_t>& indices, double fraction,
                                               uint64_t seed);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_TRAINING_VEHICLE_FOLDS_H_
