// The four neural architectures of docs/MODEL.md served by the packed forward kernels
// (model/kernels), the weights packed once when the predictor is built.
#include <memory>
#include <utility>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "model/core/predictor.h"
#include "model/kernels/packed_model.h"

namespace trajpred {
namespace {

class NeuralPredictor final : public Predictor {
 public:
  NeuralPredictor(const ModelParams<float>& params, Isa isa, Precision precision)
      : arch_(params.arch), base_(params.base), model_(params, isa, precision) {}

  Architecture architecture() const override { return arch_; }

 protected:
  void PredictBatch(const float* scenes, const SlotMask* masks, int n,
                    float* futures) const override {
    model_.Forward(scenes, masks, n, futures);
    if (base_ == OutputBase::kConstantVelocity) ShiftByConstantVelocity(scenes, n, 1, futures);
  }

 private:
  Architecture arch_;
  OutputBase base_;
  PackedModel model_;
};

}  // namespace

std::unique_ptr<Predictor> MakePredictor(ModelParams<float> params) {
  return MakePredictor(std::move(params), SelectedIsa());
}

std::unique_ptr<Predictor> MakePredictor(ModelParams<float> params, Isa isa) {
  if (!TraitsOf(params.arch).has_weights) return MakeConstantVelocityPredictor();
  if (!IsaSupported(isa)) isa = Isa::kBaseline;
  return std::make_unique<NeuralPredictor>(params, isa, Precision::kFp32);
}

absl::StatusOr<std::unique_ptr<Predictor>> MakePredictorIn(ModelParams<float> params,
                                                           Precision precision) {
  if (precision == Precision::kFp32 || !TraitsOf(params.arch).has_weights) {
    return MakePredictor(std::move(params));
  }
  if (!PrecisionSupported(precision)) {
    return absl::FailedPreconditionError(
        absl::StrCat(PrecisionName(precision),
                     " precision needs a CPU with AVX-512F, AVX512BW and AVX512_BF16; this "
                     "one lacks them"));
  }
  return std::make_unique<NeuralPredictor>(params, SelectedIsa(), precision);
}

}  // namespace trajpred
