#include "model/training/adam.h"

#include <cmath>
#include <utility>
#include <vector>

#include "model/training/param_tensors.h"

namespace trajpred {

Adam::Adam(const ModelParams<float>& params, AdamOptions options,
           std::vector<double> tensor_lr_scale)
    : options_(options),
      tensor_lr_scale_(std::move(tensor_lr_scale)),
      m_(ZerosLike(params)),
      v_(ZerosLike(params)) {}

void Adam::Step(ModelParams<float>& params, const ModelParams<float>& grads) {
  ++steps_;
  const double bias1 = 1 - std::pow(options_.beta1, static_cast<double>(steps_));
  const double bias2_sqrt = std::sqrt(1 - std::pow(options_.beta2, static_cast<double>(steps_)));
  const float beta1 = static_cast<float>(options_.beta1);
  const float beta2 = static_cast<float>(options_.beta2);
  const float one_minus_beta1 = static_cast<float>(1 - options_.beta1);
  const float one_minus_beta2 = static_cast<float>(1 - options_.beta2);
  const float bias2_sqrt_f = static_cast<float>(bias2_sqrt);
  const float eps = static_cast<float>(options_.eps);
  std::vector<ParamTensor<float>> p = ParamTensorsOf(params);
  std::vector<ParamTensor<float>> m = ParamTensorsOf(m_);
  std::vector<ParamTensor<float>> v = ParamTensorsOf(v_);
  std::vector<ParamTensor<const float>> g = ParamTensorsOf(grads);
  for (size_t t = 0; t < p.size(); ++t) {
    const double lr = options_.lr * (tensor_lr_scale_.empty() ? 1.0 : tensor_lr_scale_[t]);
    if (lr == 0) continue;
    const float step_size = static_cast<float>(lr / bias1);
    const float decay = static_cast<float>(1 - lr * options_.weight_decay);
    using Array = Eigen::Map<Eigen::ArrayXf>;
    Array pa(p[t].data, p[t].size), ma(m[t].data, m[t].size), va(v[t].data, v[t].size);
    const Eigen::Map<const Eigen::ArrayXf> ga(g[t].data, g[t].size);
    if (options_.weight_decay != 0) pa *= decay;
    ma = ma * beta1 + one_minus_beta1 * ga;
    va = va * beta2 + one_minus_beta2 * ga * ga;
    pa -= step_size * ma / (va.sqrt() / bias2_sqrt_f + eps);
  }
}

}  // namespace trajpred
