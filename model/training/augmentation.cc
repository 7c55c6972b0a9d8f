#include "model/training/augmentation.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "model/core/scene_layout.h"

namespace trajpred {
namespace {

// Uniform in (0, 1]: never 0, so its logarithm is finite.
double UnitInterval(std::mt19937_64& rng) {
  return (static_cast<double>(rng() >> 11) + 1.0) * 0x1.0p-53;
}

}  // namespace

void MirrorPiece(float* scene, float* future) {
  for (int col = 0; col < 3; ++col) {
    float* left = scene + SceneIndex(col, 0, 0);
    float* right = scene + SceneIndex(6 + col, 0, 0);
    std::swap_ranges(left, left + kHistoryPoints * kCoords, right);
  }
  for (int s = 0; s < kSlots; ++s) {
    for (int p = 0; p < kHistoryPoints; ++p) scene[SceneIndex(s, p, 0)] *= -1;
  }
  for (int p = 0; p < kFuturePoints; ++p) future[FutureIndex(p, 0)] *= -1;
}

SlotMask MirrorSlotMask(SlotMask mask) {
  constexpr SlotMask kLeftLane = 0b000000111, kOwnLane = 0b000111000, kRightLane = 0b111000000;
  return static_cast<SlotMask>((mask & kOwnLane) | (mask & kLeftLane) << 6 |
                               (mask & kRightLane) >> 6);
}

void AddNeighbourNoise(float* scene, double sigma, std::mt19937_64& rng) {
  for (int s = 0; s < kSlots; ++s) {
    if (s == kEgoSlot) continue;
    for (int i = 0; i < kHistoryPoints * kCoords; i += 2) {
      const double radius = sigma * std::sqrt(-2 * std::log(UnitInterval(rng)));
      const double angle = 2 * std::numbers::pi * UnitInterval(rng);
      float* point = scene + SceneIndex(s, 0, 0) + i;
      point[0] += static_cast<float>(radius * std::cos(angle));
      point[1] += static_cast<float>(radius * std::sin(angle));
    }
  }
}

}  // namespace trajpred
