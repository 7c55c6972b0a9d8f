// The one interface every architecture serves: N ego-centred scenes in feet → N futures.
//
// A Predictor is immutable once built and safe to call from many threads at once. Each calling
// thread reuses its own scratch space, so the single-scene path allocates nothing after the
// first call; a batch runs as matrix–matrix products, in chunks that stay in cache.
#ifndef TRAJPRED_MODEL_CORE_PREDICTOR_H_
#define TRAJPRED_MODEL_CORE_PREDICTOR_H_

#include <memory>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/types/span.h"
#include "model/core/architecture.h"
#include "model/core/model_params.h"
#include "model/core/scene_layout.h"
#include "model/kernels/isa.h"

namespace trajpred {

class Predictor {
 public:
  virtual ~Predictor() = default;

  virtual Architecture architecture() const = 0;

  // scenes holds n·kSceneFloats values (see scene_layout.h), futures n·kFutureFloats; n ≥ 0.
  // InvalidArgument if the sizes disagree. Inputs are not checked for finiteness here: that
  // is the caller's validation (a NaN in gives NaN out, never a crash).
  absl::Status Predict(absl::Span<const float> scenes, absl::Span<float> futures) const;

 protected:
  // n scenes, sizes already checked.
  virtual void PredictBatch(const float* scenes, int n, float* futures) const = 0;
};

// A predictor for the given parameters (for constant_velocity, no parameters are read): the
// weights packed once for the forward kernels of SelectedIsa() (model/kernels/isa.h).
std::unique_ptr<Predictor> MakePredictor(ModelParams<float> params);

// The same with the kernels of `isa`, which must be supported by this CPU (IsaSupported).
std::unique_ptr<Predictor> MakePredictor(ModelParams<float> params, Isa isa);

// The forward pass of the layer code (model/layers, which training differentiates) instead of
// the packed kernels: the reference the kernels are tested against, and slower.
std::unique_ptr<Predictor> MakeLayerPredictor(ModelParams<float> params);

// The ego's last velocity from its last two history points, held for 5 s.
std::unique_ptr<Predictor> MakeConstantVelocityPredictor();

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_CORE_PREDICTOR_H_
