// The constant-velocity baseline: the ego keeps the velocity of its last history step.
#include "model/core/predictor.h"

namespace trajpred {
namespace {

constexpr float kStepsPerFuturePoint =
    static_cast<float>(kFutureStepSeconds / kHistoryStepSeconds);  // 2.5

// The extrapolation of one scene's ego, future point k, coordinate c.
inline float Extrapolated(const float* scene, int k, int c) {
  const float last = scene[SceneIndex(kEgoSlot, kHistoryPoints - 1, c)];
  const float step = last - scene[SceneIndex(kEgoSlot, kHistoryPoints - 2, c)];
  return last + step * kStepsPerFuturePoint * static_cast<float>(k + 1);
}

class ConstantVelocityPredictor final : public Predictor {
 public:
  Architecture architecture() const override { return Architecture::kConstantVelocity; }

 protected:
  // Reads the ego alone, whose slot is never empty: the masks change nothing.
  void PredictBatch(const float* scenes, const SlotMask* /*masks*/, int n,
                    float* futures) const override {
    for (int s = 0; s < n; ++s) {
      const float* scene = scenes + static_cast<size_t>(s) * kSceneFloats;
      float* future = futures + static_cast<size_t>(s) * kFutureFloats;
      for (int c = 0; c < kCoords; ++c) {
        for (int k = 0; k < kFuturePoints; ++k)
          future[FutureIndex(k, c)] = Extrapolated(scene, k, c);
      }
    }
  }
};

}  // namespace

std::unique_ptr<Predictor> MakeConstantVelocityPredictor() {
  return std::make_unique<ConstantVelocityPredictor>();
}

void ShiftByConstantVelocity(const float* scenes, int n, float sign, float* futures) {
  for (int s = 0; s < n; ++s) {
    const float* scene = scenes + static_cast<size_t>(s) * kSceneFloats;
    float* future = futures + static_cast<size_t>(s) * kFutureFloats;
    for (int c = 0; c < kCoords; ++c) {
      for (int k = 0; k < kFuturePoints; ++k) {
        future[FutureIndex(k, c)] += sign * Extrapolated(scene, k, c);
      }
    }
  }
}

}  // namespace trajpred
