#include "client/replay_frames.h"

#include "gtest/gtest.h"
#include "model/core/scene_layout.h"
#include "proto/codec/stream_codec.h"
#include "tests/client/replay_traffic.h"

namespace trajpred::client {
namespace {

// Every vehicle of the frame, in metres, in both forms; nothing outside the recording.
TEST(NgsimSceneFrameTest, CarriesEveryVehicleOfTheFrameInMetresTypedOrPacked) {
  const TrackFile file = testing::StraightRoad(3, 4, 99);
  const Recording& rec = file.recordings.at(0);
  const FrameIndex frames(rec);
  const trajpred::v1::SceneFrame typed = NgsimSceneFrame(frames, 40);
  const trajpred::v1::SceneFrame packed = NgsimSceneFrame(frames, 40, true);
  EXPECT_EQ(typed.frame_id(), 40);
  EXPECT_EQ(typed.time_us(), 4'000'000);
  EXPECT_EQ(packed.time_us(), 4'000'000);
  ASSERT_EQ(typed.vehicles_size(), 12);
  EXPECT_FALSE(typed.has_packed_vehicles());
  EXPECT_EQ(packed.vehicles_size(), 0);
  ASSERT_TRUE(api::CheckPackedVehicles(packed.packed_vehicles(), "packed_vehicles").ok());
  ASSERT_EQ(packed.packed_vehicles().count(), 12);
  for (int i = 0; i < 12; ++i) {
    const trajpred::v1::VehicleObservation& v = typed.vehicles(i);
    const TrackRow& row = rec.row(*rec.FindTrack(v.id()), 40);
    EXPECT_EQ(v.lane(), row.lane);
    EXPECT_EQ(v.x(), row.x * kMetresPerFoot);
    EXPECT_EQ(v.y(), row.y * kMetresPerFoot);
    const api::PackedVehicle p = api::PackedVehicleAt(packed.packed_vehicles(), i);
    EXPECT_EQ(p.id, v.id());
    EXPECT_EQ(p.lane, v.lane());
    EXPECT_EQ(p.x, v.x());
    EXPECT_EQ(p.y, v.y());
  }
  EXPECT_EQ(NgsimSceneFrame(frames, 100).vehicles_size(), 0);
  EXPECT_EQ(NgsimSceneFrame(frames, 100, true).packed_vehicles().count(), 0);
}

}  // namespace
}  // namespace trajpred::client
