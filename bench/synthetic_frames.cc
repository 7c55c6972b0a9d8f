#include "bench/synthetic_frames.h"

#include <cmath>
#include <string>
#include <vector>

namespace trajpred {

trajpred::v1::StreamRequest SyntheticFrame(int64_t frame_id, int vehicles, bool packed) {
  trajpred::v1::StreamRequest r;
  trajpred::v1::SceneFrame* f = r.mutable_frame();
  f->set_frame_id(frame_id);
  f->set_time_us(frame_id * kScaleFrameUs);
  const double t = static_cast<double>(frame_id * kScaleFrameUs) * 1e-6;
  std::vector<int32_t> id_lane;
  std::vector<double> xy;
  for (int i = 0; i < vehicles; ++i) {
    const int lane = 1 + i % 8;
    const double x = 3.7 * lane + 0.3 * std::sin(0.7 * t + i);
    const double y = 20.0 * (i / 8) + 1.5 * lane + (25.0 + 0.01 * (i % 97)) * t;
    if (packed) {
      id_lane.insert(id_lane.end(), {1 + i, lane});
      xy.insert(xy.end(), {x, y});
      continue;
    }
    trajpred::v1::VehicleObservation* v = f->add_vehicles();
    v->set_id(1 + i);
    v->set_lane(lane);
    v->set_x(x);
    v->set_y(y);
  }
  if (packed) {
    // Little-endian on every platform this builds for (x86-64, AArch64).
    trajpred::v1::PackedVehicles* p = f->mutable_packed_vehicles();
    p->set_count(vehicles);
    p->set_id_lane(std::string(reinterpret_cast<const char*>(id_lane.data()),
                               id_lane.size() * sizeof(int32_t)));
    p->set_xy(std::string(reinterpret_cast<const char*>(xy.data()), xy.size() * sizeof(double)));
  }
  return r;
}

}  // namespace trajpred
