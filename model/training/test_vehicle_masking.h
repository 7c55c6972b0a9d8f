// Closing the neighbour channel of the vehicle folds (vehicle_folds.h). A vehicle fold keeps a
// test ego out of training as an ego, but its track is still read by the training pieces that
// hold it as a neighbour, over the very seconds it is tested on, which flatters the models that
// read neighbours. Here every slot of a training piece that holds one of the test egos is
// emptied, as if the neighbour search had found no vehicle there (docs/MODEL.md, "Empty slots"),
// so that no position of a test vehicle is in any training input. The egos around it still
// reacted to it (their own futures are what they are), which no split by vehicle can remove.
#ifndef TRAJPRED_MODEL_TRAINING_TEST_VEHICLE_MASKING_H_
#define TRAJPRED_MODEL_TRAINING_TEST_VEHICLE_MASKING_H_

#include <cstddef>
#include <vector>

#include "model/dataset/dataset.h"

namespace trajpred {

struct MaskedTestVehicles {
  size_t slots_emptied = 0;   // present slots that held a test ego
  size_t pieces_touched = 0;  // training pieces that lost at least one slot
};

// Empties, in `data` and `masks`, every slot of the pieces listed in `train` whose vehicle
// (same source and period) is the ego of a piece listed in `test`: its bit is cleared in the
// mask and its scene values are set to zero. `masks` is empty (every slot present) or has one
// mask per piece; when a slot is emptied and it is empty, it is filled with kAllSlots first.
// The ego slot is never touched (a training piece's ego is never a test ego in a vehicle fold;
// when it is, the piece is left as it is).
MaskedTestVehicles EmptyTestVehicleSlots(Dataset& data, std::vector<SlotMask>& masks,
                                         const std::vector<size_t>& train,
                                         const std::vector<size_t>& test);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_TRAINING_TEST_VEHICLE_MASKING_H_
