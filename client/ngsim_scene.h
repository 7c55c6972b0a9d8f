// A wire scene built from an NGSIM file for one vehicle at one frame, with the pipeline's own
// code (model/tracks, model/scene, model/dataset: reader, neighbour search, piece extraction),
// and the vehicle's true future: what `trajpred-client predict --ngsim` sends and compares against.
#ifndef TRAJPRED_CLIENT_NGSIM_SCENE_H_
#define TRAJPRED_CLIENT_NGSIM_SCENE_H_

#include <array>
#include <cstdint>
#include <string>

#include "absl/status/statusor.h"
#include "model/core/scene_layout.h"
#include "trajpred/v1/trajpred.pb.h"

namespace trajpred::client {

struct NgsimScene {
  trajpred::v1::Scene scene;       // metres, NGSIM's road frame (Local_X, Local_Y × 0.3048)
  trajpred::v1::Trajectory truth;  // the vehicle's recorded future, same frame
  std::array<int32_t, kSlots> vehicle_ids{};  // slot order, the ego at index 4
  int period = 0;
};

// `period` < 0: the first recording period holding the vehicle. Errors say why no scene exists
// (vehicle absent, history or future too short, a neighbour missing…).
absl::StatusOr<NgsimScene> SceneFromNgsim(const std::string& path, int32_t vehicle_id,
                                          int32_t frame, int period);

}  // namespace trajpred::client

#endif  // TRAJPRED_CLIENT_NGSIM_SCENE_H_
