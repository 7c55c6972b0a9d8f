// The parameters of one neural architecture, as the layers use them, and their conversion from
// and to PyTorch-named tensors (the state_dict() of docs/MODEL.md).
#ifndef TRAJPRED_MODEL_CORE_MODEL_PARAMS_H_
#define TRAJPRED_MODEL_CORE_MODEL_PARAMS_H_

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "model/core/architecture.h"
#include "model/layers/conv2x2.h"
#include "model/layers/linear.h"
#include "model/layers/lstm.h"

namespace trajpred {

// A dense float tensor in row-major (PyTorch) order.
struct Tensor {
  std::vector<int64_t> shape;
  std::vector<float> data;
};
using TensorMap = std::map<std::string, Tensor>;

// What a network's outputs are relative to. kOrigin, the paper's: the future positions
// themselves (ego-centred feet). kConstantVelocity: the positions minus the ego's
// constant-velocity extrapolation (MakeConstantVelocityPredictor), which the predictor adds back.
// The output layer maps the decoder's tanh-bounded state linearly, so the displacements it can
// reach are bounded by its weights: trained on the chunk's speeds, at most ~100–140 m in 5 s.
// Relative to constant velocity, it carries corrections, whatever the speed.
enum class OutputBase : uint8_t { kOrigin, kConstantVelocity };

absl::string_view OutputBaseName(OutputBase base);  // "origin", "constant_velocity"
// InvalidArgument naming the accepted names.
absl::StatusOr<OutputBase> ParseOutputBase(absl::string_view name);

// One member per row of the layer table (layer_table.h), which is how code that is not about
// one particular layer reaches them: ForEachLayer(p.arch, visit, p). Members an architecture
// does not have stay empty.
template <typename T>
struct ModelParams {
  Architecture arch = Architecture::kCnnLstm;
  OutputBase base = OutputBase::kOrigin;  // not a tensor: model files record it in metadata
  LinearParams<T> emb;
  LstmParams<T> enc;
  LinearParams<T> fc_e;
  Conv2x2Params<T> conv1;  // packed, see conv2x2.h
  Conv2x2Params<T> conv2;
  LinearParams<T> fc_i;
  LinearParams<T> fc_n;
  LstmParams<T> dec;
  LinearParams<T> out;
};

// Checks that `tensors` is exactly ExpectedTensors(arch) (no missing, extra or misshapen
// tensor, every value finite) and converts it. Errors name the offending tensor.
absl::StatusOr<ModelParams<float>> ParamsFromTensors(Architecture arch, const TensorMap& tensors);

// The inverse: PyTorch names and layouts.
TensorMap TensorsFromParams(const ModelParams<float>& params);

// PyTorch's default initialisation (uniform ±1/√fan_in for Linear and Conv2d, ±1/√hidden for
// LSTM), deterministic for a seed.
ModelParams<float> InitParams(Architecture arch, uint64_t seed);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_CORE_MODEL_PARAMS_H_
