#include "client/replay_frames.h"

#include "model/core/scene_layout.h"

namespace trajpred::client {

trajpred::v1::SceneFrame NgsimSceneFrame(const FrameIndex& frames, int32_t frame) {
  trajpred::v1::SceneFrame out;
  out.set_frame_id(frame);
  out.set_time_us(static_cast<int64_t>(frame) * kNgsimFrameUs);
  absl::Span<const VehicleState> vehicles = frames.at(frame);
  out.mutable_vehicles()->Reserve(static_cast<int>(vehicles.size()));
  for (const VehicleState& v : vehicles) {
    trajpred::v1::VehicleObservation* o = out.add_vehicles();
    o->set_id(v.id);
    o->set_lane(v.lane);
    o->set_x(v.x * kMetresPerFoot);
    o->set_y(v.y * kMetresPerFoot);
  }
  return out;
}

}  // namespace trajpred::client
