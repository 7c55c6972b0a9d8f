#include "model/core/trained_range.h"

#include <cmath>
#include <map>
#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "model/core/model_params.h"
#include "model/core/scene_layout.h"
#include "model/weights/model_file.h"

namespace trajpred {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

// A scene (ego-centred feet) whose ego drives with constant acceleration: `speed` m/s now,
// `accel` m/s², `lateral` m/s sideways; the neighbours are left zero.
std::vector<float> EgoScene(double speed, double accel, double lateral) {
  std::vector<float> scene(kSceneFloats, 0.0f);
  for (int t = 0; t < kHistoryPoints; ++t) {
    const double ago = (kHistoryPoints - 1 - t) * kHistoryStepSeconds;
    // Positions relative to now: x = -lateral·ago, y = -(speed·ago − accel·ago²/2).
    scene[SceneIndex(kEgoSlot, t, 0)] = static_cast<float>(-lateral * ago / kMetresPerFoot);
    scene[SceneIndex(kEgoSlot, t, 1)] =
        static_cast<float>(-(speed * ago - 0.5 * accel * ago * ago) / kMetresPerFoot);
  }
  return scene;
}

TEST(TrainedRangeTest, EgoMotionIsTheLastSecondsSpeedsAndTheAccelerationBetweenTheEnds) {
  // The last second's mean speed is the speed half a second ago.
  const std::array<double, kRangeQuantities> m = EgoMotionOf(EgoScene(14.0, 0.8, -0.5).data());
  EXPECT_NEAR(m[static_cast<int>(RangeQuantity::kEgoSpeed)], 14.0 - 0.8 * 0.5, 1e-4);
  EXPECT_NEAR(m[static_cast<int>(RangeQuantity::kEgoAcceleration)], 0.8, 1e-4);
  EXPECT_NEAR(m[static_cast<int>(RangeQuantity::kEgoLateralSpeed)], -0.5, 1e-4);
}

TEST(TrainedRangeTest, TheRangeIsTheHalfPercentileAtEachEnd) {
  // Speeds 0, 1, …, 200 m/s: the 0.5th percentile is 1 and the 99.5th 199; the acceleration is
  // 0 throughout and the lateral speed -1 … 1.
  std::vector<float> scenes;
  std::vector<size_t> all;
  for (int i = 0; i <= 200; ++i) {
    const std::vector<float> s = EgoScene(i, 0.0, (i - 100) / 100.0);
    scenes.insert(scenes.end(), s.begin(), s.end());
    all.push_back(i);
  }
  const std::optional<TrainedRange> range = MeasureTrainedRange(scenes.data(), all);
  ASSERT_TRUE(range.has_value());
  EXPECT_EQ(range->pieces, 201);
  EXPECT_NEAR(range->low[0], 1.0, 1e-3);
  EXPECT_NEAR(range->high[0], 199.0, 1e-3);
  EXPECT_NEAR(range->low[1], 0.0, 1e-3);
  EXPECT_NEAR(range->high[1], 0.0, 1e-3);
  EXPECT_NEAR(range->low[2], -0.99, 1e-3);
  EXPECT_NEAR(range->high[2], 0.99, 1e-3);
  // Only the pieces asked for count.
  const std::vector<size_t> two = {10, 20};
  const std::optional<TrainedRange> some = MeasureTrainedRange(scenes.data(), two);
  ASSERT_TRUE(some.has_value());
  EXPECT_NEAR(some->low[0], 10.05, 1e-3);
  EXPECT_NEAR(some->high[0], 19.95, 1e-3);
  EXPECT_FALSE(MeasureTrainedRange(scenes.data(), {}).has_value());
}

TEST(TrainedRangeTest, TheMetadataRoundTripsRoundedOutwards) {
  TrainedRange range;
  range.pieces = 42;
  range.low = {9.20649, -1.19411, -1.11301};
  range.high = {18.81049, 1.41201, 0.82901};
  const std::string json = TrainedRangeJson(range);
  EXPECT_EQ(json,
            "{\"quantiles\":[0.005,0.995],\"pieces\":42,\"ego_speed_mps\":[9.206,18.811],"
            "\"ego_acceleration_mps2\":[-1.195,1.413],\"ego_lateral_speed_mps\":[-1.114,0.83]}");
  absl::StatusOr<std::optional<TrainedRange>> back = TrainedRangeOf({{kTrainedRangeKey, json}});
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_TRUE(back->has_value());
  EXPECT_EQ((*back)->pieces, 42);
  EXPECT_THAT((*back)->low, ElementsAre(9.206, -1.195, -1.114));
  EXPECT_THAT((*back)->high, ElementsAre(18.811, 1.413, 0.83));
}

TEST(TrainedRangeTest, AbsentIsNoRangeAndMalformedIsRefusedNamingTheKey) {
  absl::StatusOr<std::optional<TrainedRange>> none = TrainedRangeOf({{"seed", "1"}});
  ASSERT_TRUE(none.ok());
  EXPECT_FALSE(none->has_value());
  const std::string ok_rest = "\"ego_acceleration_mps2\":[-1,1],\"ego_lateral_speed_mps\":[-1,1]";
  const std::map<std::string, std::string> bad = {
      {"[1, 2]", "not a JSON object"},
      {"{", "not a JSON object"},
      {"{" + ok_rest + "}", "has no ego_speed_mps"},
      {"{\"ego_speed_mps\":[1]," + ok_rest + "}", "ego_speed_mps is not a [low, high] pair"},
      {"{\"ego_speed_mps\":[\"1\",2]," + ok_rest + "}", "ego_speed_mps is not a [low, high] pair"},
      {"{\"ego_speed_mps\":[3,2]," + ok_rest + "}", "ego_speed_mps is not a finite range"},
  };
  for (const auto& [value, message] : bad) {
    absl::StatusOr<std::optional<TrainedRange>> r = TrainedRangeOf({{kTrainedRangeKey, value}});
    ASSERT_FALSE(r.ok()) << value;
    EXPECT_THAT(r.status().message(), HasSubstr(std::string(kTrainedRangeKey) + ": " + message));
  }
  // A quantity this version does not know is ignored.
  absl::StatusOr<std::optional<TrainedRange>> more = TrainedRangeOf(
      {{kTrainedRangeKey, "{\"ego_speed_mps\":[1,2]," + ok_rest + ",\"ego_jerk\":[0,1]}"}});
  ASSERT_TRUE(more.ok()) << more.status();
  EXPECT_TRUE(more->has_value());
}

TEST(TrainedRangeTest, EachQuantityOutsideIsFlaggedAndDescribed) {
  TrainedRange range;
  range.low = {9.0, -1.0, -1.0};
  range.high = {19.0, 1.0, 1.0};
  EXPECT_EQ(CheckTrainedRange(range, EgoScene(14.0, 0.0, 0.0).data()), 0);
  const std::vector<float> fast = EgoScene(23.0, 0.0, 0.0);
  EXPECT_EQ(CheckTrainedRange(range, fast.data()), 0b001);
  const std::vector<float> braking_aside = EgoScene(12.0, -3.0, 1.5);
  const RangeFlags flags = CheckTrainedRange(range, braking_aside.data());
  EXPECT_EQ(flags, 0b110);
  const std::vector<RangeExcess> excess = RangeExcesses(range, braking_aside.data(), flags);
  ASSERT_EQ(excess.size(), 2u);
  EXPECT_EQ(excess[0].quantity, RangeQuantity::kEgoAcceleration);
  EXPECT_NEAR(excess[0].value, -3.0, 1e-4);
  EXPECT_EQ(excess[1].quantity, RangeQuantity::kEgoLateralSpeed);
  EXPECT_EQ(DescribeExcess(RangeExcesses(range, fast.data(), 0b001)[0]),
            "ego_speed_mps 23.00 is outside the trained range [9.00, 19.00]");
}

TEST(TrainedRangeTest, AModelFileCarriesItsRangeAndRefusesAMalformedOne) {
  const ModelParams<float> params = InitParams(Architecture::kVanillaLstm, 1);
  absl::StatusOr<LoadedModel> old = LoadModelFromBytes(SerializeModel(params, {}));
  ASSERT_TRUE(old.ok()) << old.status();
  EXPECT_FALSE(old->trained_range.has_value());
  TrainedRange range;
  range.pieces = 3;
  range.low = {9.0, -1.0, -1.0};
  range.high = {19.0, 1.0, 1.0};
  absl::StatusOr<LoadedModel> recorded =
      LoadModelFromBytes(SerializeModel(params, {{kTrainedRangeKey, TrainedRangeJson(range)}}));
  ASSERT_TRUE(recorded.ok()) << recorded.status();
  ASSERT_TRUE(recorded->trained_range.has_value());
  EXPECT_EQ(recorded->trained_range->high[0], 19.0);
  absl::StatusOr<LoadedModel> broken =
      LoadModelFromBytes(SerializeModel(params, {{kTrainedRangeKey, "fast"}}));
  ASSERT_FALSE(broken.ok());
  EXPECT_THAT(broken.status().message(), HasSubstr("model file: trained_range: not a JSON"));
}

}  // namespace
}  // namespace trajpred
