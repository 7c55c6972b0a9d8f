// The augmentations on hand-made pieces, against values computed by hand.
#include "model/training/augmentation.h"

#include <cmath>
#include <vector>

#include "gtest/gtest.h"
#include "model/core/scene_layout.h"

namespace trajpred {
namespace {

// Slot s, point p at (x, y) = (s·100 + p, 1000 + s·10 + p); future point k at (k + 0.5, 50·k).
void HandMadePiece(std::vector<float>& scene, std::vector<float>& future) {
  scene.assign(kSceneFloats, 0);
  future.assign(kFutureFloats, 0);
  for (int s = 0; s < kSlots; ++s) {
    for (int p = 0; p < kHistoryPoints; ++p) {
      scene[SceneIndex(s, p, 0)] = static_cast<float>(s * 100 + p);
      scene[SceneIndex(s, p, 1)] = static_cast<float>(1000 + s * 10 + p);
    }
  }
  for (int k = 0; k < kFuturePoints; ++k) {
    future[FutureIndex(k, 0)] = k + 0.5f;
    future[FutureIndex(k, 1)] = 50.0f * k;
  }
}

TEST(AugmentationTest, MirrorMapsTheSceneToItsHandComputedMirror) {
  std::vector<float> scene, future;
  HandMadePiece(scene, future);
  MirrorPiece(scene.data(), future.data());
  // Point `point` of 0-based slot `slot` of the mirrored scene is (x, y).
  const auto expect_point = [&](int slot, int point, float x, float y) {
    EXPECT_EQ(scene[SceneIndex(slot, point, 0)], x) << slot << "/" << point;
    EXPECT_EQ(scene[SceneIndex(slot, point, 1)], y) << slot << "/" << point;
  };
  // Left-lane following (slot 1, 0-based 0) now holds the right-lane following vehicle (slot 7,
  // 0-based 6) with x negated: point 3 was (603, 1063).
  expect_point(0, 3, -603.0f, 1063.0f);
  // Left-lane nearest ← right-lane nearest (0-based 7): point 0 was (700, 1070).
  expect_point(1, 0, -700.0f, 1070.0f);
  // Right-lane preceding (0-based 8) ← left-lane preceding (0-based 2): point 15 was (215, 1035).
  expect_point(8, 15, -215.0f, 1035.0f);
  // Right-lane following (0-based 6) ← left-lane following (0-based 0): point 15 was (15, 1015).
  expect_point(6, 15, -15.0f, 1015.0f);
  // The own lane stays in its slots: own-lane following point 2 was (302, 1032), the ego's
  // point 9 (409, 1049), own-lane preceding point 1 (501, 1051).
  expect_point(3, 2, -302.0f, 1032.0f);
  expect_point(4, 9, -409.0f, 1049.0f);
  expect_point(5, 1, -501.0f, 1051.0f);
  // The future: lateral negated, longitudinal kept; point 4 was (4.5, 200).
  EXPECT_EQ(future[FutureIndex(4, 0)], -4.5f);
  EXPECT_EQ(future[FutureIndex(4, 1)], 200.0f);
  // Every value, by the rule: slot s holds slot mirror(s) with x negated.
  std::vector<float> original_scene, original_future;
  HandMadePiece(original_scene, original_future);
  constexpr int kMirror[kSlots] = {6, 7, 8, 3, 4, 5, 0, 1, 2};
  for (int s = 0; s < kSlots; ++s) {
    for (int p = 0; p < kHistoryPoints; ++p) {
      EXPECT_EQ(scene[SceneIndex(s, p, 0)], -original_scene[SceneIndex(kMirror[s], p, 0)]);
      EXPECT_EQ(scene[SceneIndex(s, p, 1)], original_scene[SceneIndex(kMirror[s], p, 1)]);
    }
  }
  // A mirror twice is the identity.
  MirrorPiece(scene.data(), future.data());
  EXPECT_EQ(scene, original_scene);
  EXPECT_EQ(future, original_future);
}

TEST(AugmentationTest, MirrorExchangesTheSideLanesOfTheSlotMask) {
  // Left lane following and nearest present, right lane empty, own lane full.
  EXPECT_EQ(MirrorSlotMask(0b000111011), 0b011111000);
  EXPECT_EQ(MirrorSlotMask(kAllSlots), kAllSlots);
  EXPECT_EQ(MirrorSlotMask(SlotBit(kEgoSlot)), SlotBit(kEgoSlot));
  // Each slot's bit goes where MirrorPiece moves that slot's history.
  constexpr int kMirror[kSlots] = {6, 7, 8, 3, 4, 5, 0, 1, 2};
  for (int s = 0; s < kSlots; ++s) EXPECT_EQ(MirrorSlotMask(SlotBit(s)), SlotBit(kMirror[s])) << s;
  for (int mask = 0; mask <= kAllSlots; ++mask) {
    ASSERT_EQ(MirrorSlotMask(MirrorSlotMask(static_cast<SlotMask>(mask))), mask);
  }
}

TEST(AugmentationTest, NeighbourNoiseLeavesTheEgoAndHasTheAskedSpread) {
  std::vector<float> scene, future;
  HandMadePiece(scene, future);
  const std::vector<float> original = scene;
  std::mt19937_64 rng(5);
  double sum = 0, squares = 0;
  int n = 0;
  for (int round = 0; round < 200; ++round) {
    scene = original;
    AddNeighbourNoise(scene.data(), 2.0, rng);
    for (size_t i = 0; i < kSceneFloats; ++i) {
      const double d = scene[i] - original[i];
      if (i >= SceneIndex(kEgoSlot, 0, 0) && i < SceneIndex(kEgoSlot + 1, 0, 0)) {
        ASSERT_EQ(d, 0) << "the ego's history moved at " << i;
        continue;
      }
      sum += d, squares += d * d, ++n;
    }
  }
  // 200 × 8 × 32 = 51,200 deviates of sd 2: mean within ±0.03, sd within ±1 %.
  EXPECT_NEAR(sum / n, 0, 0.03);
  EXPECT_NEAR(std::sqrt(squares / n), 2.0, 0.02);
  std::mt19937_64 again(5);
  scene = original;
  AddNeighbourNoise(scene.data(), 2.0, again);
  std::vector<float> first = original;
  std::mt19937_64 once(5);
  AddNeighbourNoise(first.data(), 2.0, once);
  EXPECT_EQ(scene, first) << "the same generator state must give the same noise";
}

}  // namespace
}  // namespace trajpred
