// The train/test split of docs/MODEL.md, recorded in each piece.
//   random: the paper's — the pieces shuffled with a seeded generator, the first
//     round(test_fraction × N) are test, the rest train;
//   vehicle: no ego vehicle on both sides — egos (source, period, vehicle id) shuffled, and whole
//     egos go to test until it holds at least round(test_fraction × N) pieces.
// The shuffle is a Fisher–Yates on std::mt19937_64 (whose sequence the standard fixes), so a
// seed gives the same split on every platform.
#ifndef TRAJPRED_MODEL_DATASET_SPLIT_H_
#define TRAJPRED_MODEL_DATASET_SPLIT_H_

#include <cstdint>
#include <vector>

#include "model/dataset/dataset.h"

namespace trajpred {

enum class SplitMode { kRandom, kVehicle };

void AssignSplit(SplitMode mode, uint64_t seed, double test_fraction,
                 std::vector<PieceInfo>* pieces);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_DATASET_SPLIT_H_
