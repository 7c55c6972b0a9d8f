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

struct PieceInfo {
  uint32_t source = 0;     // index into Dataset::sources
  int32_t period = 0;      // recording period within the source (combined CSVs hold several)
  int32_t vehicle_id = 0;  // the ego
  int32_t frame = 0;       // the current frame t
  int32_t lane_change_frame = -1;  // the ego's lane change; -1 when egos are every vehicle
  Split split = Split::kTrain;
  int32_t neighbour_ids[kSlots] = {};  // vehicle ids in slot order (the ego at kEgoSlot)
};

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

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_DATASET_DATASET_H_
