// Helpers shared by the model tests: random plausible scenes and their slot masks.
#ifndef TRAJPRED_TESTS_MODEL_TEST_UTIL_H_
#define TRAJPRED_TESTS_MODEL_TEST_UTIL_H_

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "model/core/scene_layout.h"

namespace trajpred::testing {

// n highway scenes, ego-centred feet: lanes 12 ft apart, gaps up to 120 ft, 30–80 ft/s.
inline std::vector<float> RandomScenes(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  std::normal_distribution<float> noise(0.0f, 0.05f);
  std::vector<float> scenes(static_cast<size_t>(n) * kSceneFloats);
  for (int s = 0; s < n; ++s) {
    for (int slot = 0; slot < kSlots; ++slot) {
      const float x0 = slot == kEgoSlot ? 0.0f : 12.0f * static_cast<float>(slot / 3 - 1);
      const float y0 =
          slot == kEgoSlot ? 0.0f : static_cast<float>(slot % 3 - 1) * (30.0f + 90.0f * unit(rng));
      const float speed = 30.0f + 50.0f * unit(rng);
      const float drift = 4.0f * (unit(rng) - 0.5f);
      for (int t = 0; t < kHistoryPoints; ++t) {
        const float ago = static_cast<float>((kHistoryPoints - 1 - t) * kHistoryStepSeconds);
        float* p = scenes.data() + static_cast<size_t>(s) * kSceneFloats + SceneIndex(slot, t, 0);
        p[0] = x0 - drift * ago + noise(rng);
        p[1] = y0 - speed * ago + noise(rng);
      }
    }
  }
  return scenes;
}

// n slot masks, scene s with s mod 9 of its eight neighbours empty (which ones drawn from
// `seed`), so that every count 0–8 occurs once n ≥ 9.
inline std::vector<SlotMask> RandomMasks(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::vector<SlotMask> masks;
  for (int s = 0; s < n; ++s) {
    int neighbours[kSlots - 1];
    for (int k = 0, slot = 0; slot < kSlots; ++slot) {
      if (slot != kEgoSlot) neighbours[k++] = slot;
    }
    std::shuffle(neighbours, neighbours + kSlots - 1, rng);
    SlotMask mask = kAllSlots;
    for (int k = 0; k < s % kSlots; ++k) mask &= static_cast<SlotMask>(~SlotBit(neighbours[k]));
    masks.push_back(mask);
  }
  return masks;
}

// Overwrites every empty slot's history with `value` (NaN, or a huge number), which the model
// must never read.
inline void FillEmptySlots(std::vector<float>& scenes, const std::vector<SlotMask>& masks,
                           float value) {
  for (size_t s = 0; s < masks.size(); ++s) {
    for (int slot = 0; slot < kSlots; ++slot) {
      if (SlotPresent(masks[s], slot)) continue;
      std::fill_n(scenes.begin() + s * kSceneFloats + SceneIndex(slot, 0, 0),
                  kHistoryPoints * kCoords, value);
    }
  }
}

}  // namespace trajpred::testing

#endif  // TRAJPRED_TESTS_MODEL_TEST_UTIL_H_
