// Plausible random highway pieces for tests and timing (never for results): nine vehicles on
// three lanes about 12 ft apart, 30–80 ft/s, some egos changing lane, with a little noise.
// Deterministic for a seed.
#ifndef TRAJPRED_MODEL_TRAINING_SYNTHETIC_DATASET_H_
#define TRAJPRED_MODEL_TRAINING_SYNTHETIC_DATASET_H_

#include <cstdint>

#include "model/dataset/dataset.h"

namespace trajpred {

// `pieces` pieces, the last test_fraction of them marked kTest; ego vehicle ids cycle over
// `vehicles` so that vehicle-level code has something to group, and each ego changes lane at
// a frame within ±130 frames of the piece's.
Dataset SyntheticDataset(int pieces, uint64_t seed, double test_fraction = 0.3, int vehicles = 100);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_TRAINING_SYNTHETIC_DATASET_H_
