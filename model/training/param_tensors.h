// Generic access to the tensors of a ModelParams<T>, in the layers' own layouts: what the
// optimiser, the gradient checks and the checkpoints iterate over.
#ifndef TRAJPRED_MODEL_TRAINING_PARAM_TENSORS_H_
#define TRAJPRED_MODEL_TRAINING_PARAM_TENSORS_H_

#include <algorithm>
#include <string>
#include <vector>

#include "absl/strings/string_view.h"
#include "absl/types/span.h"
#include "model/core/layer_table.h"
#include "model/core/model_params.h"

namespace trajpred {

// One contiguous parameter tensor. Names are the PyTorch ones, but the conv kernels are in the
// packed layout of conv2x2.h (out × 4·in), so these are not state_dict() tensors.
template <typename T>
struct ParamTensor {
  std::string name;
  T* data;
  Eigen::Index size;
};

namespace internal {
template <typename T, typename P>
std::vector<ParamTensor<T>> TensorsOf(P& p) {
  std::vector<ParamTensor<T>> out;
  ForEachLayer(
      p.arch,
      [&](const LayerSpec& layer, auto& params) {
        ForEachTensor(
            layer,
            [&](absl::string_view suffix, absl::Span<const int64_t>, auto& member) {
              out.push_back({TensorName(layer, suffix), member.data(), member.size()});
            },
            params);
      },
      p);
  return out;
}
}  // namespace internal

// The tensors the architecture has, in the layer table's order. The pointers stay valid while `p`
// is not resized.
template <typename T>
std::vector<ParamTensor<T>> ParamTensorsOf(ModelParams<T>& p) {
  return internal::TensorsOf<T>(p);
}
template <typename T>
std::vector<ParamTensor<const T>> ParamTensorsOf(const ModelParams<T>& p) {
  return internal::TensorsOf<const T>(p);
}

// The same parameters in another scalar type.
template <typename U, typename T>
ModelParams<U> CastParams(const ModelParams<T>& p) {
  ModelParams<U> q;
  q.arch = p.arch;
  ForEachLayer(
      p.arch,
      [](const LayerSpec& layer, const auto& from, auto& to) {
        ForEachTensor(
            layer,
            [](absl::string_view, absl::Span<const int64_t>, const auto& a, auto& b) {
              b = a.template cast<U>();
            },
            from, to);
      },
      p, q);
  return q;
}

// Parameters of the same shapes as `p`, all zero (gradient accumulators, Adam moments).
template <typename T>
ModelParams<T> ZerosLike(const ModelParams<T>& p) {
  ModelParams<T> z = p;
  for (ParamTensor<T>& t : ParamTensorsOf(z)) std::fill_n(t.data, t.size, T(0));
  return z;
}

template <typename T>
void SetZero(ModelParams<T>& p) {
  for (ParamTensor<T>& t : ParamTensorsOf(p)) std::fill_n(t.data, t.size, T(0));
}

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_TRAINING_PARAM_TENSORS_H_
