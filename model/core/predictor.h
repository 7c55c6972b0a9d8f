// The one interface every architecture serves: N ego-centred scenes in feet, each with the slot
// mask of which neighbours it holds (scene_layout.h; none given: all nine), → N futures.
//
// A Predictor is immutable once built and safe to call from many threads at once. Each calling
// thread reuses its own scratch space, so the single-scene path allocates nothing after the
// first call; a batch runs as matrix–matrix products, in chunks that stay in cache.
#ifndef TRAJPRED_MODEL_CORE_PREDICTOR_H_
#define TRAJPRED_MODEL_CORE_PREDICTOR_H_

#include <memory>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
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
  // masks is empty (every slot of every scene present) or holds one mask per scene. An empty
  // slot's encoder is not run and its history values are not read, whatever they hold
  // (docs/MODEL.md, "Empty slots"); architectures that read only the ego ignore the masks.
  // InvalidArgument if the sizes disagree or a mask fails CheckSlotMasks. Inputs are not
  // checked for finiteness here: that is the caller's validation (a NaN in a present slot gives
  // NaN out, never a crash). A scene whose mask is kAllSlots is predicted exactly as without
  // a mask.
  absl::Status Predict(absl::Span<const float> scenes, absl::Span<const SlotMask> masks,
                       absl::Span<float> futures) const;
  absl::Status Predict(absl::Span<const float> scenes, absl::Span<float> futures) const {
    return Predict(scenes, {}, futures);
  }

 protected:
  // n ≥ 1 scenes, sizes already checked; masks is null when every slot of every scene is
  // present, otherwise n masks that passed CheckSlotMasks.
  virtual void PredictBatch(const float* scenes, const SlotMask* masks, int n,
                            float* futures) const = 0;
};

// OkStatus when every mask has the ego's bit and no bit beyond the nine slots; otherwise
// InvalidArgument naming the first offending mask as "<what> <index>" and the slot. This is
// the check Predict applies; the trainer and the evaluation apply it to a dataset's pieces.
absl::Status CheckSlotMasks(absl::Span<const SlotMask> masks, absl::string_view what = "scene");

// A predictor for the given parameters (for constant_velocity, no parameters are read): the
// weights packed once for the forward kernels of SelectedIsa() (model/kernels/isa.h).
std::unique_ptr<Predictor> MakePredictor(ModelParams<float> params);

// The same with the kernels of `isa`, which must be supported by this CPU (IsaSupported).
std::unique_ptr<Predictor> MakePredictor(ModelParams<float> params, Isa isa);

// The same in `precision` (model/kernels/isa.h): fp32 as MakePredictor(params), bf16 with the
// bf16 kernel. FailedPrecondition, naming the CPU feature, if this CPU cannot run it
// (PrecisionSupported); constant_velocity has no weights and ignores the precision.
absl::StatusOr<std::unique_ptr<Predictor>> MakePredictorIn(ModelParams<float> params,
                                                           Precision precision);

// The forward pass of the layer code (model/layers, which training differentiates) instead of
// the packed kernels: the reference the kernels are tested against, and slower.
std::unique_ptr<Predictor> MakeLayerPredictor(ModelParams<float> params);

// The ego's last velocity from its last two history points, held for 5 s.
std::unique_ptr<Predictor> MakeConstantVelocityPredictor();

// Adds `sign` (+1 or −1) times that extrapolation of each of the n scenes to its future: how a
// network whose outputs are relative to constant velocity (OutputBase) is served (+1) and
// trained (its targets, −1).
void ShiftByConstantVelocity(const float* scenes, int n, float sign, float* futures);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_CORE_PREDICTOR_H_
