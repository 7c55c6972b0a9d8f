// Adam (Kingma & Ba) exactly as PyTorch 1.13's torch.optim.Adam computes it without weight
// decay or amsgrad: bias corrections in double, the element-wise update in float. With a
// weight decay it is torch.optim.AdamW: every parameter (biases too) is first multiplied by
// 1 − lr·weight_decay, decoupled from the gradient and its moments (Loshchilov & Hutter).
#ifndef TRAJPRED_MODEL_TRAINING_ADAM_H_
#define TRAJPRED_MODEL_TRAINING_ADAM_H_

#include <cstdint>
#include <vector>

#include "model/core/model_params.h"

namespace trajpred {

struct AdamOptions {
  double lr = 1e-3;
  double beta1 = 0.9;
  double beta2 = 0.999;
  double eps = 1e-8;
  double weight_decay = 0;  // AdamW's; 0 is plain Adam
};

class Adam {
 public:
  // Moments start at zero, shaped like `params`. `tensor_lr_scale` is empty (every tensor at
  // lr) or holds one factor per tensor in ParamTensorsOf's order, multiplying lr (and so the
  // decay, as a PyTorch parameter group with that lr would); a tensor of factor 0 is frozen:
  // neither it nor its moments change.
  Adam(const ModelParams<float>& params, AdamOptions options,
       std::vector<double> tensor_lr_scale = {});

  // One update of `params` with `grads` (same architecture and shapes).
  void Step(ModelParams<float>& params, const ModelParams<float>& grads);

  // The state, for checkpoints: steps taken and the two moment estimates.
  int64_t steps() const { return steps_; }
  ModelParams<float>& first_moment() { return m_; }
  ModelParams<float>& second_moment() { return v_; }
  void set_steps(int64_t steps) { steps_ = steps; }

 private:
  AdamOptions options_;
  std::vector<double> tensor_lr_scale_;
  int64_t steps_ = 0;
  ModelParams<float> m_;
  ModelParams<float> v_;
};

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_TRAINING_ADAM_H_
