#include "client/replay_offline.h"

#include <cmath>
#include <memory>
#include <vector>

#include "absl/strings/str_format.h"
#include "gtest/gtest.h"
#include "model/core/scene_layout.h"
#include "tests/tracks/synthetic_traffic.h"

namespace trajpred::client {
namespace {

// Seven lanes of six vehicles 60 ft apart, all from 4 ft/frame with the same acceleration of
// 0.02 ft/frame², over frames 0–299. Constant velocity, taking the velocity of the last 0.2 s of
// history (that of one frame before now), misses every vehicle's position k frames ahead by
// a·k + a·k²/2 ft along the road and nothing across it, whatever the frame.
constexpr double kAccel = 0.02;
constexpr int kLanes = 7;
constexpr int kPerLane = 6;

TrackFile AcceleratingRoad() {
  std::vector<testing::SyntheticVehicle> road;
  int32_t id = 1;
  for (int lane = 1; lane <= kLanes; ++lane) {
    for (int k = 0; k < kPerLane; ++k) {
      road.push_back({id++, 0, 299, [lane](int32_t) { return lane; },
                      [lane](int32_t) { return testing::LaneCentre(lane); },
                      [k](int32_t f) { return 60.0 * k + 4.0 * f + kAccel / 2 * f * f; }});
    }
  }
  return testing::ParseOrDie(testing::Render(road, {}));
}

absl::StatusOr<HorizonRmse> ConstantVelocityRmse(FrameRange range) {
  const TrackFile file = AcceleratingRoad();
  const Recording& rec = file.recordings.at(0);
  const FrameIndex frames(rec);
  const std::unique_ptr<Predictor> constant_velocity = MakeConstantVelocityPredictor();
  return OfflineRmse(rec, frames, range, *constant_velocity);
}

TEST(OfflineRmseTest, ScoresEveryPieceOfTheFramesInEveryLane) {
  const absl::StatusOr<HorizonRmse> rmse = ConstantVelocityRmse(FrameRange{100, 150});
  ASSERT_TRUE(rmse.ok()) << rmse.status();
  // The vehicles with all eight neighbours: lanes 2–6, not first or last of their lane, at each
  // of the 51 frames. The dataset's default lanes (1–4) would give fewer.
  EXPECT_EQ(rmse->n(), (kLanes - 2) * (kPerLane - 2) * 51);
  std::string expected = absl::StrFormat("| cv | %d |", rmse->n());
  for (int h = 1; h <= 5; ++h) {
    const double k = 10.0 * h;
    absl::StrAppendFormat(&expected, " %.4f |", (kAccel * k + kAccel * k * k / 2) * kMetresPerFoot);
  }
  EXPECT_EQ(rmse->Row("cv"), expected);
}

TEST(OfflineRmseTest, FramesWithoutAFullHistoryGiveNoPiece) {
  const absl::StatusOr<HorizonRmse> rmse = ConstantVelocityRmse(FrameRange{0, 29});
  ASSERT_TRUE(rmse.ok()) << rmse.status();
  EXPECT_EQ(rmse->n(), 0);
}

}  // namespace
}  // namespace trajpred::client
