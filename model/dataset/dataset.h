// A dataset of pieces (docs/MODEL.md): ego-centred scenes and the ego's true futures, with where
// each piece came from and which side of the split it is on. Built by `trajpred dataset` or mixed
// from others by `trajpred merge`, read by the trainer and the evaluator.
#ifndef TRAJPRED_MODEL_DATASET_DATASET_H_
#define TRAJPRED_MODEL_DATASET_DATASET_H_

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "model/core/scene_layout.h"

namespace trajpred {

enum class Split : uint8_t { kTrain = 0, kTest = 1 };

// A neighbour slot where the search found no vehicle (kNoVehicle of model/scene/neighbours.h).
inline constexpr int32_t kNoNeighbourId = -1;

struct PieceInfo {
  uint32_t source = 0;     // index into Dataset::sources
  int32_t period = 0;      // recording period within the source (combined CSVs hold several)
  int32_t vehicle_id = 0;  // the ego
  int32_t frame = 0;       // the current frame t
  int32_t lane_change_frame = -1;  // the ego's lane change; -1 when egos are every vehicle
  Split split = Split::kTrain;
  // Vehicle ids in slot order (the ego at kEgoSlot) as the neighbour search found them;
  // kNoNeighbourId where it found none. A slot with an id may still be empty in `slots` (a
  // neighbour whose history is shorter than 3 s, docs/MODEL.md "Empty slots").
  int32_t neighbour_ids[kSlots] = {};
  // Which slots the scene holds (scene_layout.h); an empty slot's scene values are zero and
  // never read. Pieces of the paper's mode and of files of version 1 are complete.
  SlotMask slots = kAllSlots;
  int32_t lane = 0;  // the ego's lane at the current frame; 0 when unknown (files of version 1)
};

// Present neighbours of a slot mask: 0 to 8 (the ego is not counted).
inline int PresentNeighbours(SlotMask mask) {
  int n = 0;
  for (int s = 0; s < kSlots; ++s) n += s != kEgoSlot && SlotPresent(mask, s);
  return n;
}

struct DatasetSource {
  std::string path;
  std::string sha256;
};

struct Dataset {
  std::vector<float> scenes;   // pieces × kSceneFloats, ego-centred feet
  std::vector<float> futures;  // pieces × kFutureFloats, ego-centred feet
  std::vector<PieceInfo> pieces;
  std::vector<DatasetSource> sources;
  std::map<std::string, std::string>
      options;  // how it was built: lanes, frames, egos, split, seed…

  size_t size() const { return pieces.size(); }
  const float* scene(size_t i) const { return scenes.data() + i * kSceneFloats; }
  const float* future(size_t i) const { return futures.data() + i * kFutureFloats; }
};

// The pieces' slot masks as the trainer, the evaluation and Predictor take them: empty when
// every piece is complete (so that complete datasets run exactly as before masks existed),
// otherwise one per piece.
inline std::vector<SlotMask> SlotMasksOf(const Dataset& data) {
  std::vector<SlotMask> masks;
  for (const PieceInfo& p : data.pieces) {
    if (p.slots != kAllSlots) {
      masks.reserve(data.size());
      for (const PieceInfo& q : data.pieces) masks.push_back(q.slots);
      break;
    }
  }
  return masks;
}

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_DATASET_DATASET_H_
