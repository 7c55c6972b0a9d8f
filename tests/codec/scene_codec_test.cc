#include "proto/codec/scene_codec.h"

#include <bit>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <random>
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

std::string Packed(const v1::Scene& scene) {
  std::string xy;
  EXPECT_TRUE(AppendPackedScene(scene, &xy).ok());
  return xy;
}

// Both forms give the model the same floats and the caller the same doubles, also for absolute
// coordinates of ~10^6 m (UTM), where float32 would already be off by decimetres.
TEST(SceneCodecTest, PackedAndTypedAreBitIdentical) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> jitter(-40.0, 40.0);
  for (const double base : {0.0, 5e3, 1e6, 6.5e6, -9.9e6}) {
    for (int k = 0; k < 20; ++k) {
      v1::Scene scene = Highway();
      for (v1::Track& track : *scene.mutable_tracks()) {
        for (v1::Point& p : *track.mutable_points()) {
          p.set_x(base + p.x() + jitter(rng));
          p.set_y(base + p.y() + jitter(rng));
        }
      }
      std::vector<float> typed(kSceneFloats), packed(kSceneFloats);
      EgoOrigin typed_origin, packed_origin;
      ASSERT_FALSE(EncodeScene(scene, "scene", typed.data(), &typed_origin).has_value());
      const std::string xy = Packed(scene);
      ASSERT_EQ(xy.size(), kPackedSceneBytes);
      ASSERT_FALSE(EncodePackedScene(xy.data(), "scene", packed.data(), &packed_origin));
      EXPECT_EQ(std::memcmp(typed.data(), packed.data(), typed.size() * sizeof(float)), 0);
      EXPECT_EQ(typed_origin.x, packed_origin.x);
      EXPECT_EQ(typed_origin.y, packed_origin.y);

      std::vector<float> future(kFutureFloats);
      for (size_t i = 0; i < future.size(); ++i) future[i] = typed[i * 7] + 0.1f * i;
      v1::Trajectory want, got;
      DecodeFuture(future.data(), typed_origin, &want);
      std::string packed_future(kPackedFutureBytes, '\0');
      DecodePackedFuture(future.data(), packed_origin, packed_future.data());
      UnpackFuture(packed_future.data(), &got);
      EXPECT_EQ(got.SerializeAsString(), want.SerializeAsString());
    }
  }
}

TEST(SceneCodecTest, PackedBytesAreLittleEndianFloat64InSlotPointXyOrder) {
  const v1::Scene scene = Highway();
  const std::string xy = Packed(scene);
  // Slot 2 (index 1), point 3, y: 5000 + 20 + 15.
  const size_t at = ((1 * kHistoryPoints + 3) * 2 + 1) * sizeof(double);
  unsigned char bytes[8];
  std::memcpy(bytes, xy.data() + at, 8);
  uint64_t bits = 0;
  for (int i = 7; i >= 0; --i) bits = (bits << 8) | bytes[i];
  EXPECT_EQ(std::bit_cast<double>(bits), 5035.0);
}

// Every refusal of the typed form that the packed form can express, with the same problem.
TEST(SceneCodecTest, PackedRefusesWhatTypedRefusesWithTheSameProblem) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  const std::vector<std::function<void(v1::Scene&)>> spoils = {
      [nan](v1::Scene& s) { s.mutable_tracks(8)->mutable_points(3)->set_x(nan); },
      [inf](v1::Scene& s) { s.mutable_tracks(0)->mutable_points(0)->set_y(-inf); },
      [nan](v1::Scene& s) { s.mutable_tracks(4)->mutable_points(15)->set_x(nan); },
      [inf](v1::Scene& s) { s.mutable_tracks(4)->mutable_points(15)->set_y(inf); },
      [](v1::Scene& s) { s.mutable_tracks(5)->mutable_points(9)->set_y(3e12); },
      [](v1::Scene& s) { s.mutable_tracks(1)->mutable_points(15)->set_x(5000.0); },
      [](v1::Scene& s) { s.mutable_tracks(2)->mutable_points(7)->set_y(-1e6); },
  };
  for (size_t i = 0; i < spoils.size(); ++i) {
    v1::Scene scene = Highway();
    spoils[i](scene);
    std::vector<float> out(kSceneFloats, 12345.0f);
    EgoOrigin origin;
    const std::optional<SceneProblem> typed = EncodeScene(scene, "scenes[4]", out.data(), &origin);
    const std::optional<SceneProblem> packed =
        EncodePackedScene(Packed(scene).data(), "scenes[4]", out.data(), &origin);
    ASSERT_TRUE(typed.has_value()) << i;
    ASSERT_TRUE(packed.has_value()) << i;
    EXPECT_EQ(packed->slot, typed->slot) << i;
    EXPECT_EQ(packed->point, typed->point) << i;
    EXPECT_EQ(packed->message, typed->message) << i;
    EXPECT_THAT(packed->message, HasSubstr("scenes[4] slot ")) << i;
    EXPECT_THAT(out, Each(Eq(12345.0f))) << i;
  }
}

TEST(SceneCodecTest, PackedScenesOfTheWrongLengthOrCountAreNamed) {
  v1::PackedScenes packed;
  packed.set_count(2);
  packed.set_xy(Packed(Highway()) + Packed(Highway()));
  EXPECT_TRUE(CheckPackedScenes(packed, "packed_scenes", std::nullopt).ok());
  EXPECT_THAT(CheckPackedScenes(packed, "packed_scene", 1).message(),
              HasSubstr("packed_scene: count is 2, expected 1"));
  packed.mutable_xy()->pop_back();
  const absl::Status short_xy = CheckPackedScenes(packed, "packed_scenes", std::nullopt);
  EXPECT_EQ(short_xy.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(short_xy.message(),
              HasSubstr("packed_scenes: xy has 4607 bytes, but count 2 needs 4608"));
  packed.set_count(3);
  packed.mutable_xy()->push_back('\0');
  EXPECT_THAT(CheckPackedScenes(packed, "packed_scenes", std::nullopt).message(),
              HasSubstr("xy has 4608 bytes, but count 3 needs 6912"));
  packed.set_count(-1);
  EXPECT_THAT(CheckPackedScenes(packed, "packed_scenes", std::nullopt).message(),
              HasSubstr("packed_scenes: count is -1, negative"));
}

TEST(SceneCodecTest, OnlyWellShapedScenesPack) {
  v1::Scene scene = Highway();
  scene.mutable_tracks(6)->mutable_points()->RemoveLast();
  std::string xy;
  EXPECT_THAT(AppendPackedScene(scene, &xy).message(),
              HasSubstr("slot 7 (right-lane following) has 15 points, expected 16"));
  EXPECT_TRUE(xy.empty());
}

// A track without points is an empty slot: its bit is clear, its floats are zero, and the
// packed form with its slot mask gives the same floats without reading that slot's values.
TEST(SceneCodecTest, ATrackWithoutPointsIsAnEmptySlotInBothForms) {
  v1::Scene scene = Highway();
  scene.mutable_tracks(0)->clear_points();
  scene.mutable_tracks(8)->clear_points();
  std::vector<float> typed(kSceneFloats, 12345.0f);
  EgoOrigin origin;
  SlotMask mask = 0;
  ASSERT_FALSE(EncodeScene(scene, "scene", typed.data(), &origin, &mask).has_value());
  EXPECT_EQ(mask, 0x0FE);
  for (int t = 0; t < kHistoryPoints; ++t) {
    EXPECT_EQ(typed[SceneIndex(0, t, 0)], 0.0f);
    EXPECT_EQ(typed[SceneIndex(8, t, 1)], 0.0f);
  }
  // Without a mask the caller takes complete scenes only, as before.
  const std::optional<SceneProblem> strict = EncodeScene(scene, "scene", typed.data(), &origin);
  ASSERT_TRUE(strict.has_value());
  EXPECT_EQ(strict->slot, 1);
  EXPECT_THAT(strict->message, HasSubstr("slot 1 (left-lane following) has 0 points"));

  std::string xy, masks;
  ASSERT_TRUE(AppendPackedScene(scene, &xy, &masks).ok());
  EXPECT_EQ(masks, std::string("\xfe\0\0\0", 4));
  v1::PackedScenes packed;
  packed.set_count(1);
  packed.set_xy(xy);
  packed.set_slot_masks(masks);
  ASSERT_TRUE(CheckPackedScenes(packed, "packed_scenes", 1).ok());
  EXPECT_EQ(PackedSlotMask(packed, 0), 0x0FEu);
  // An empty slot's values are not read: NaN there changes nothing.
  const double nan = std::nan("");
  std::memcpy(packed.mutable_xy()->data() + SceneIndex(8, 3, 0) * sizeof(double), &nan,
              sizeof(nan));
  std::vector<float> from_packed(kSceneFloats, 12345.0f);
  EgoOrigin packed_origin;
  ASSERT_FALSE(EncodePackedScene(packed.xy().data(), "scene", from_packed.data(), &packed_origin,
                                 PackedSlotMask(packed, 0))
                   .has_value());
  EXPECT_EQ(std::memcmp(from_packed.data(), typed.data(), kSceneFloats * sizeof(float)), 0);
  EXPECT_EQ(packed_origin.x, origin.x);
  EXPECT_EQ(packed_origin.y, origin.y);
  // Without slot_masks every slot is present.
  packed.clear_slot_masks();
  EXPECT_EQ(PackedSlotMask(packed, 0), kAllSlots);
}

TEST(SceneCodecTest, AnEmptyEgoOrAMaskTheModelRefusesIsNamed) {
  v1::Scene scene = Highway();
  scene.mutable_tracks(kEgoSlot)->clear_points();
  std::vector<float> out(kSceneFloats, 12345.0f);
  EgoOrigin origin;
  SlotMask mask = 0;
  std::optional<SceneProblem> p = EncodeScene(scene, "scenes[2]", out.data(), &origin, &mask);
  ASSERT_TRUE(p.has_value());
  EXPECT_EQ(p->slot, 5);
  EXPECT_EQ(p->point, -1);
  EXPECT_EQ(p->message, "scenes[2] slot 5 (ego) has no points: the ego slot is never empty");
  std::string xy, masks;
  EXPECT_THAT(AppendPackedScene(scene, &xy, &masks).message(), HasSubstr("slot 5 (ego)"));

  const std::string good = Packed(Highway());
  p = EncodePackedScene(good.data(), "scenes[2]", out.data(), &origin, 0x1EF);
  ASSERT_TRUE(p.has_value());
  EXPECT_EQ(p->slot, 5);
  EXPECT_EQ(p->message,
            "scenes[2] slot 5 (ego) is empty in slot mask 0x1ef: the ego slot is never empty");
  p = EncodePackedScene(good.data(), "scenes[2]", out.data(), &origin, 0x3FF);
  ASSERT_TRUE(p.has_value());
  EXPECT_EQ(p->slot, 0);
  EXPECT_THAT(p->message, HasSubstr("scenes[2] slot mask 0x3ff has bits beyond slot 9"));
  EXPECT_THAT(out, Each(Eq(12345.0f)));

  v1::PackedScenes packed;
  packed.set_count(2);
  packed.set_xy(good + good);
  packed.set_slot_masks(std::string(7, '\0'));
  EXPECT_THAT(CheckPackedScenes(packed, "packed_scenes", std::nullopt).message(),
              HasSubstr("packed_scenes: slot_masks has 7 bytes, but count 2 needs 8"));
}

}  // namespace
}  // namespace trajpred::api
