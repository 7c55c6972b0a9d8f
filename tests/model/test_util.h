// Helpers shared by the model tests: random plausible scenes and random parameters.
#ifndef TRAJPRED_TESTS_MODEL_TEST_UTIL_H_
#define TRAJPRED_TESTS_MODEL_TEST_UTIL_H_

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

}  // namespace trajpred::testing

#endif  // TRAJPRED_TESTS_MODEL_TEST_UTIL_H_
