// Generic access to the tensors of a ModelParams<T>, in the layers' own layouts: what the
// optimiser, the gradient checks and the checkpoints iterate over.
#ifndef TRAJPRED_MODEL_TRAINING_PARAM_TENSORS_H_
#define TRAJPRED_MODEL_TRAINING_PARAM_TENSORS_H_

#include <algorithm>
#include <string>
#include <vector>

#include "model/core/architecture.h"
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
template <typename P, typename T>
void AddLinear(std::vector<ParamTensor<T>>& out, const std::string& name, P& p) {
  out.push_back({name + ".weight", p.weight.data(), p.weight.size()});
  out.push_back({name + ".bias", p.bias.data(), p.bias.size()});
}
template <typename P, typename T>
void AddLstm(std::vector<ParamTensor<T>>& out, const std::string& name, P& p) {
  out.push_back({name + ".weight_ih_l0", p.w_ih.data(), p.w_ih.size()});
  out.push_back({name + ".weight_hh_l0", p.w_hh.data(), p.w_hh.size()});
  out.push_back({name + ".bias_ih_l0", p.b_ih.data(), p.b_ih.size()});
  out.push_back({name + ".bias_hh_l0", p.b_hh.data(), p.b_hh.size()});
}

template <typename T, typename P>
std::vector<ParamTensor<T>> TensorsOf(P& p) {
  const ArchitectureTraits traits = TraitsOf(p.arch);
  std::vector<ParamTensor<T>> out;
  if (!traits.has_weights) return out;
  AddLinear(out, "emb", p.emb);
  AddLstm(out, "enc", p.enc);
  if (traits.has_ego_channel) AddLinear(out, "fc_e", p.fc_e);
  if (traits.has_cnn) {
    AddLinear(out, "conv1", p.conv1);
    AddLinear(out, "conv2", p.conv2);
  }
  if (traits.has_fc_interaction) AddLinear(out, "fc_i", p.fc_i);
  if (traits.has_cnn || traits.has_fc_interaction) AddLinear(out, "fc_n", p.fc_n);
  AddLstm(out, "dec", p.dec);
  AddLinear(out, "out", p.out);
  return out;
}
}  // namespace internal

// The tensors the architecture has, in a fixed order. The pointers stay valid while `p` is
// not resized.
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
  auto linear = [](const LinearParams<T>& l) {
    return LinearParams<U>{l.weight.template cast<U>(), l.bias.template cast<U>()};
  };
  auto lstm = [](const LstmParams<T>& l) {
    return LstmParams<U>{l.w_ih.template cast<U>(), l.w_hh.template cast<U>(),
                         l.b_ih.template cast<U>(), l.b_hh.template cast<U>()};
  };
  ModelParams<U> q;
  q.arch = p.arch;
  q.emb = linear(p.emb);
  q.enc = lstm(p.enc);
  q.fc_e = linear(p.fc_e);
  q.conv1 = linear(p.conv1);
  q.conv2 = linear(p.conv2);
  q.fc_i = linear(p.fc_i);
  q.fc_n = linear(p.fc_n);
  q.dec = lstm(p.dec);
  q.out = linear(p.out);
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
