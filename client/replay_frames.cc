#include "client/replay_frames.h"

#include <limits>

#include "model/core/scene_layout.h"
#include "proto/codec/stream_codec.h"

namespace trajpred::client {

trajpred::v1::SceneFrame NgsimSceneFrame(const FrameIndex& frames, int32_t frame, bool packed) {
  return NgsimSceneFrame(frames, frame, packed, -std::numeric_limits<double>::infinity(),
                         std::numeric_limits<double>::infinity());
}

trajpred::v1::SceneFrame NgsimSceneFrame(const FrameIndex& frames, int32_t frame, bool packed,
                                         double y_from, double y_to) {
  trajpred::v1::SceneFrame out;
  out.set_frame_id(frame);
  out.set_time_us(static_cast<int64_t>(frame) * kNgsimFrameUs);
  absl::Span<const VehicleState> vehicles = frames.at(frame);
  auto inside = [&](const VehicleState& v) {
    const double y = v.y * kMetresPerFoot;
    return y >= y_from && y <= y_to;
  };
  if (packed) {
    trajpred::v1::PackedVehicles* p = out.mutable_packed_vehicles();
    p->mutable_id_lane()->reserve(vehicles.size() * 2 * sizeof(int32_t));
    p->mutable_xy()->reserve(vehicles.size() * 2 * sizeof(double));
    for (const VehicleState& v : vehicles) {
      if (!inside(v)) continue;
      api::AppendPackedVehicle({v.id, v.lane, v.x * kMetresPerFoot, v.y * kMetresPerFoot}, p);
    }
    return out;
  }
  out.mutable_vehicles()->Reserve(static_cast<int>(vehicles.size()));
  for (const VehicleState& v : vehicles) {
    if (!inside(v)) continue;
    trajpred::v1::VehicleObservation* o = out.add_vehicles();
    o->set_id(v.id);
    o->set_lane(v.lane);
    o->set_x(v.x * kMetresPerFoot);
    o->set_y(v.y * kMetresPerFoot);
  }
  return out;
}

}  // namespace trajpred::client
