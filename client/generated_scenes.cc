#include "client/generated_scenes.h"

#include "model/core/scene_layout.h"

namespace trajpred::client {

trajpred::v1::Scene GenerateScene(std::mt19937_64& rng, double origin_x, double origin_y) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const double ego_x = origin_x + (unit(rng) - 0.5);
  const double ego_y = origin_y + (unit(rng) - 0.5) * 4.0;
  trajpred::v1::Scene scene;
  for (int slot = 0; slot < kSlots; ++slot) {
    const int lane = slot / 3 - 1;   // -1 left, 0 own, +1 right
    const int along = slot % 3 - 1;  // -1 following, 0 nearest/ego, +1 preceding
    const bool ego = slot == kEgoSlot;
    const double x_now = ego ? ego_x : ego_x + 3.7 * lane + (unit(rng) - 0.5) * 0.6;
    const double gap =
        along == 0 && lane != 0 ? (unit(rng) - 0.5) * 10.0 : along * (10.0 + 25.0 * unit(rng));
    const double y_now = ego ? ego_y : ego_y + gap;
    const double speed = 20.0 + 12.0 * unit(rng);  // m/s
    const double drift = (unit(rng) - 0.5) * 0.8;  // m/s lateral
    trajpred::v1::Track* track = scene.add_tracks();
    for (int t = 0; t < kHistoryPoints; ++t) {
      const double ago = (kHistoryPoints - 1 - t) * kHistoryStepSeconds;
      trajpred::v1::Point* p = track->add_points();
      p->set_x(x_now - drift * ago);
      p->set_y(y_now - speed * ago);
    }
  }
  return scene;
}

}  // namespace trajpred::client
