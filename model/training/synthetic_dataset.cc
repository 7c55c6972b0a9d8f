#include "model/training/synthetic_dataset.h"

#include <cmath>
#include <random>
#include <string>

namespace trajpred {

Dataset SyntheticDataset(int pieces, uint64_t seed, double test_fraction, int vehicles) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  std::uniform_real_distribution<float> uniform(0.0f, 1.0f);
  Dataset d;
  d.scenes.resize(static_cast<size_t>(pieces) * kSceneFloats);
  d.futures.resize(static_cast<size_t>(pieces) * kFutureFloats);
  d.pieces.resize(pieces);
  d.sources.push_back({"synthetic", ""});
  d.options["synthetic_seed"] = std::to_string(seed);
  const int first_test = static_cast<int>(std::lround(pieces * (1.0 - test_fraction)));
  for (int i = 0; i < pieces; ++i) {
    PieceInfo& info = d.pieces[i];
    info.vehicle_id = 1 + i % vehicles;
    info.frame = 100 + i;
    info.lane_change_frame = info.frame + static_cast<int>(uniform(rng) * 261) - 130;
    info.split = i >= first_test ? Split::kTest : Split::kTrain;
    // The ego's lateral motion: a smooth lane change of 12 ft centred on lane_change_frame
    // (towards a random side), over about 4 s.
    const float side = uniform(rng) < 0.5f ? -12.0f : 12.0f;
    const float ego_speed = 30.0f + 50.0f * uniform(rng);
    auto ego_x = [&](float seconds_from_now) {
      const float frames =
          seconds_from_now * 10.0f + static_cast<float>(info.frame - info.lane_change_frame);
      return side / (1.0f + std::exp(-frames / 8.0f));
    };
    const float x_now = ego_x(0.0f);
    float* scene = d.scenes.data() + static_cast<size_t>(i) * kSceneFloats;
    for (int slot = 0; slot < kSlots; ++slot) {
      const float lane = static_cast<float>(slot / 3 - 1);
      const float pos = static_cast<float>(slot % 3 - 1);
      const float x0 = lane * (12.0f + 0.5f * normal(rng));
      const float y0 = pos * (30.0f + 90.0f * uniform(rng));
      const float speed = slot == kEgoSlot ? ego_speed : 30.0f + 50.0f * uniform(rng);
      const float drift = 0.5f * normal(rng);
      info.neighbour_ids[slot] = slot == kEgoSlot ? info.vehicle_id : 1000 + i * kSlots + slot;
      for (int t = 0; t < kHistoryPoints; ++t) {
        const float ago = static_cast<float>(kHistoryPoints - 1 - t) * 0.2f;
        float x = x0 - drift * ago, y = y0 - speed * ago;
        if (slot == kEgoSlot) x = ego_x(-ago) - x_now, y = -speed * ago;
        scene[SceneIndex(slot, t, 0)] = x + 0.05f * normal(rng);
        scene[SceneIndex(slot, t, 1)] = y + 0.05f * normal(rng);
      }
    }
    float* future = d.futures.data() + static_cast<size_t>(i) * kFutureFloats;
    for (int k = 0; k < kFuturePoints; ++k) {
      const float ahead = 0.5f * static_cast<float>(k + 1);
      future[FutureIndex(k, 0)] = ego_x(ahead) - x_now;
      future[FutureIndex(k, 1)] = ego_speed * ahead;
    }
  }
  return d;
}

}  // namespace trajpred
