#include "tests/client/replay_traffic.h"

#include <vector>

#include "gtest/gtest.h"
#include "model/core/scene_layout.h"
#include "model/dataset/pieces.h"
#include "tests/tracks/synthetic_traffic.h"

namespace trajpred::testing {

std::string StraightRoadCsv(int lanes, int per_lane, int32_t last_frame) {
  return Render(Convoy(1, 1, lanes, 0, per_lane, 50, 0, last_frame), {});
}

TrackFile StraightRoad(int lanes, int per_lane, int32_t last_frame) {
  return ParseOrDie(StraightRoadCsv(lanes, per_lane, last_frame));
}

trajpred::v1::VehiclePrediction RecordedFuture(const Recording& recording, int32_t vehicle,
                                               int32_t frame, double dx, double dy) {
  trajpred::v1::VehiclePrediction p;
  p.set_vehicle_id(vehicle);
  const Track* track = recording.FindTrack(vehicle);
  EXPECT_NE(track, nullptr) << vehicle;
  EXPECT_TRUE(track != nullptr && track->has_frame(frame + kFutureFrames)) << vehicle;
  if (track == nullptr || !track->has_frame(frame + kFutureFrames)) return p;
  for (int k = 1; k <= kFuturePoints; ++k) {
    const TrackRow& row = recording.row(*track, frame + kFutureStepFrames * k);
    trajpred::v1::Point* point = p.mutable_future()->add_points();
    point->set_x(row.x * kMetresPerFoot + dx);
    point->set_y(row.y * kMetresPerFoot + dy);
  }
  for (int s = 0; s < kSlots; ++s) p.add_neighbour_ids(s == kEgoSlot ? vehicle : -1);
  return p;
}

}  // namespace trajpred::testing
