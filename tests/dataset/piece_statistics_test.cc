#include "model/dataset/piece_statistics.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "model/core/scene_layout.h"

namespace trajpred {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// A piece whose ego moved `lateral_ft` across the road over its history and `step_ft` (dx, dy)
// in its last 0.2 s; the other slots hold zeros.
void AddPiece(Dataset& d, int32_t vehicle, Split split, double lateral_ft, float step_dx,
              float step_dy) {
  PieceInfo info;
  info.vehicle_id = vehicle;
  info.split = split;
  d.pieces.push_back(info);
  std::vector<float> scene(kSceneFloats, 0.0f);
  scene[SceneIndex(kEgoSlot, 0, 0)] = static_cast<float>(-lateral_ft);
  scene[SceneIndex(kEgoSlot, kHistoryPoints - 2, 0)] = -step_dx;
  scene[SceneIndex(kEgoSlot, kHistoryPoints - 2, 1)] = -step_dy;
  d.scenes.insert(d.scenes.end(), scene.begin(), scene.end());
  d.futures.insert(d.futures.end(), kFutureFloats, 0.0f);
}

// The step in feet over 0.2 s of a speed in m/s.
float StepFt(double speed_ms) {
  return static_cast<float>(speed_ms * kHistoryStepSeconds / kMetresPerFoot);
}

TEST(EgoMotionTest, SpeedFromTheLastTwoHistoryPointsLateralOverTheWholeHistory) {
  Dataset d;
  d.sources.push_back({});
  AddPiece(d, 1, Split::kTrain, 2.5, 3, 4);  // 5 ft in 0.2 s: 25 ft/s
  EXPECT_NEAR(EgoSpeedMs(d.scene(0)), 25 * 0.3048, 1e-9);
  EXPECT_DOUBLE_EQ(EgoLateralMotionFt(d.scene(0)), 2.5);
  AddPiece(d, 1, Split::kTrain, -1.25, 0, 0);
  EXPECT_EQ(EgoSpeedMs(d.scene(1)), 0);
  EXPECT_DOUBLE_EQ(EgoLateralMotionFt(d.scene(1)), 1.25);  // either way across
}

TEST(SpeedBandTest, ParsesLoHiWithEitherSideOpen) {
  for (const auto& [text, low, high] :
       std::vector<std::tuple<const char*, double, double>>{{"8-22", 8, 22},
                                                            {"20-", 20, kInf},
                                                            {"-8", -kInf, 8},
                                                            {"-", -kInf, kInf},
                                                            {"0.5-1.5", 0.5, 1.5}}) {
    absl::StatusOr<SpeedBand> band = ParseSpeedBand(text);
    ASSERT_TRUE(band.ok()) << text << ": " << band.status();
    EXPECT_EQ(band->low, low) << text;
    EXPECT_EQ(band->high, high) << text;
    EXPECT_EQ(SpeedBandName(*band), text);
  }
  for (const char* text : {"", "20", "fast", "30-10", "10-10", "1-2-3", "nan-", "-inf", "a-b"}) {
    EXPECT_FALSE(ParseSpeedBand(text).ok()) << text;
  }
  EXPECT_THAT(std::string(ParseSpeedBand("30-10").status().message()),
              ::testing::HasSubstr("30-10"));
}

TEST(SpeedBandTest, HalfOpen) {
  const SpeedBand band{8, 22};
  EXPECT_TRUE(band.Contains(8));
  EXPECT_TRUE(band.Contains(21.999));
  EXPECT_FALSE(band.Contains(22));
  EXPECT_FALSE(band.Contains(7.999));
  const std::vector<SpeedBand> bands = SpeedBandsBetween({8, 22});
  ASSERT_EQ(bands.size(), 3u);
  EXPECT_EQ(SpeedBandName(bands[0]), "-8");
  EXPECT_EQ(SpeedBandName(bands[1]), "8-22");
  EXPECT_EQ(SpeedBandName(bands[2]), "22-");
  EXPECT_EQ(SpeedBandsBetween({}).size(), 1u);
}

TEST(SummarizeTest, PercentilesInterpolateBetweenRanks) {
  // Sorted: 2 4 6 10 12 14 16 24 26 30; p10 at rank 0.9, p50 at 4.5, p90 at 8.1.
  const Distribution d = Summarize({30, 2, 26, 4, 24, 6, 16, 10, 14, 12});
  EXPECT_DOUBLE_EQ(d.mean, 14.4);
  EXPECT_DOUBLE_EQ(d.min, 2);
  EXPECT_DOUBLE_EQ(d.p10, 3.8);
  EXPECT_DOUBLE_EQ(d.p50, 13);
  EXPECT_DOUBLE_EQ(d.p90, 26.4);
  EXPECT_DOUBLE_EQ(d.max, 30);
  const Distribution one = Summarize({7});
  EXPECT_EQ(one.p10, 7);
  EXPECT_EQ(one.p90, 7);
}

TEST(PieceStatisticsTest, CountsEgosAndBandsOnEachSide) {
  Dataset d;
  d.sources = {{"a", "1"}, {"b", "2"}};
  const double speeds[] = {5, 15, 25, 30};
  for (int i = 0; i < 8; ++i) {
    AddPiece(d, 1 + i % 3, i < 6 ? Split::kTrain : Split::kTest, i, 0, StepFt(speeds[i % 4]));
  }
  d.pieces[7].source = 1;  // vehicle 2 of another source: another ego
  const std::vector<SpeedBand> bands = SpeedBandsBetween({8, 22});

  const PieceStatistics all = ComputePieceStatistics(d, std::nullopt, bands);
  EXPECT_EQ(all.pieces, 8);
  EXPECT_EQ(all.egos, 4);
  ASSERT_EQ(all.speed_bands.size(), 3u);
  EXPECT_EQ(all.speed_bands[0].pieces, 2);
  EXPECT_EQ(all.speed_bands[1].pieces, 2);
  EXPECT_EQ(all.speed_bands[2].pieces, 4);
  ASSERT_TRUE(all.speed_ms && all.lateral_motion_ft);
  EXPECT_NEAR(all.speed_ms->mean, 18.75, 1e-5);
  EXPECT_NEAR(all.speed_ms->max, 30, 1e-5);
  EXPECT_DOUBLE_EQ(all.lateral_motion_ft->p50, 3.5);

  const PieceStatistics test = ComputePieceStatistics(d, Split::kTest, bands);
  EXPECT_EQ(test.pieces, 2);  // pieces 6 (25 m/s) and 7 (30 m/s)
  EXPECT_EQ(test.egos, 2);
  EXPECT_EQ(test.speed_bands[2].pieces, 2);
  EXPECT_NEAR(test.speed_ms->min, 25, 1e-5);

  Dataset none;
  const PieceStatistics empty = ComputePieceStatistics(none, std::nullopt, bands);
  EXPECT_EQ(empty.pieces, 0);
  EXPECT_FALSE(empty.speed_ms.has_value());
  EXPECT_FALSE(empty.lateral_motion_ft.has_value());
  EXPECT_EQ(empty.speed_bands.size(), 3u);
}

}  // namespace
}  // namespace trajpred
