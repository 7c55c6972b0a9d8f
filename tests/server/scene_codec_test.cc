#include "proto/codec/scene_codec.h"

#include <cmath>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "model/core/scene_layout.h"

namespace trajpred::api {
namespace {

using ::testing::Each;
using ::testing::Eq;
using ::testing::HasSubstr;

// Nine vehicles in three lanes, 25 m/s, in a frame whose origin is far from the road.
v1::Scene Highway() {
  v1::Scene scene;
  for (int slot = 0; slot < kSlots; ++slot) {
    v1::Track* track = scene.add_tracks();
    for (int t = 0; t < kHistoryPoints; ++t) {
      v1::Point* p = track->add_points();
      p->set_x(1000.0 + 3.7 * (slot / 3));
      p->set_y(5000.0 + 20.0 * (slot % 3) + 5.0 * t);
    }
  }
  return scene;
}

TEST(SceneCodecTest, EncodesEgoCentredFeet) {
  std::vector<float> out(kSceneFloats);
  EgoOrigin origin;
  ASSERT_FALSE(EncodeScene(Highway(), "scene", out.data(), &origin).has_value());
  EXPECT_DOUBLE_EQ(origin.x, 1000.0 + 3.7);
  EXPECT_DOUBLE_EQ(origin.y, 5000.0 + 20.0 + 5.0 * (kHistoryPoints - 1));
  EXPECT_FLOAT_EQ(out[SceneIndex(kEgoSlot, kHistoryPoints - 1, 0)], 0.0f);
  EXPECT_FLOAT_EQ(out[SceneIndex(kEgoSlot, 0, 1)], -75.0 / kMetresPerFoot);
}

// The fuzzer's finding: a bad point after good ones left the good ones written, although a
// refused scene is to write nothing.
TEST(SceneCodecTest, ARefusedSceneWritesNothing) {
  v1::Scene scene = Highway();
  scene.mutable_tracks(2)->mutable_points(7)->set_x(std::nan(""));
  std::vector<float> out(kSceneFloats, 12345.0f);
  EgoOrigin origin{1, 2};
  const std::optional<SceneProblem> problem = EncodeScene(scene, "scene", out.data(), &origin);
  ASSERT_TRUE(problem.has_value());
  EXPECT_EQ(problem->slot, 3);
  EXPECT_EQ(problem->point, 7);
  EXPECT_THAT(problem->message, HasSubstr("x is NaN"));
  EXPECT_THAT(out, Each(Eq(12345.0f)));
  EXPECT_EQ(origin.x, 1);
  EXPECT_EQ(origin.y, 2);
}

}  // namespace
}  // namespace trajpred::api
