// The training forward pass of every neural architecture, keeping what its backward pass needs,
// and that backward pass: the paper's loss on a batch and its gradient for every parameter.
//
// It runs the same layer functions as the served forward pass (model/layers/), in the same
// order, so what is trained is what is served; only the activation layout differs (the
// encoder's columns are time-major here, so each step's cache is a contiguous block).
// Templated on the scalar: float for training, double for the finite-difference checks.
#ifndef TRAJPRED_MODEL_TRAINING_MODEL_GRADIENTS_H_
#define TRAJPRED_MODEL_TRAINING_MODEL_GRADIENTS_H_

#include <vector>

#include "model/core/model_params.h"
#include "model/core/scene_layout.h"
#include "model/layers/tensor_types.h"

namespace trajpred {

// The loss weights of docs/MODEL.md: 20·dx² + 0.5·dy², averaged over the batch's points.
inline constexpr double kLossWeightX = 20.0;
inline constexpr double kLossWeightY = 0.5;

// The activations of one batch and their gradients. Reused across batches: after the first
// batch of a given size nothing is allocated.
template <typename T>
struct TrainingWorkspace {
  MatrixT<T> x, emb, enc_gin, enc_gates, enc_c, enc_h;  // encoder, columns (step, sequence)
  std::vector<int> cell_of;  // with empty slots: each sequence's grid cell, scene · 9 + slot
  MatrixT<T> enc_act;        // LeakyReLU of the last h, one column per grid cell
  MatrixT<T> patches, conv1, conv2, fc_i;          // interaction
  MatrixT<T> z, dec_gin, dec_gates, dec_c, dec_h;  // decoder; columns (step, sample)
  MatrixT<T> pred;                                 // 2 × (step, sample)
  // Gradients.
  MatrixT<T> d_pred, d_dec_h, d_dec_gates, d_dec_gin, d_dec_dh, d_dec_dh_prev, d_dec_c, d_z;
  MatrixT<T> d_hidden, d_conv1, d_patches, d_enc_act, d_enc_gates, d_enc_dh, d_enc_dh_prev, d_enc_c,
      d_emb;
};

// Runs the forward pass for n scenes (kSceneFloats each) with their slot masks and returns the
// mean loss against the n futures. masks is null (every slot present) or holds n masks that
// passed CheckSlotMasks (model/core/predictor.h): an empty slot's encoder is not run, its
// encoding is zero, its history values are not read, and nothing of it enters the gradient, as
// in the served forward pass. When `grads` is not null it is overwritten with ∂loss/∂params
// (same shapes as p). `pred_out`, when not null, receives the n predicted futures
// (kFutureFloats each).
template <typename T>
T LossAndGradients(const ModelParams<T>& p, const float* scenes, const SlotMask* masks,
                   const float* futures, int n, TrainingWorkspace<T>& ws, ModelParams<T>* grads,
                   float* pred_out = nullptr);

// Every slot of every scene present.
template <typename T>
T LossAndGradients(const ModelParams<T>& p, const float* scenes, const float* futures, int n,
                   TrainingWorkspace<T>& ws, ModelParams<T>* grads, float* pred_out = nullptr) {
  return LossAndGradients<T>(p, scenes, nullptr, futures, n, ws, grads, pred_out);
}

extern template float LossAndGradients<float>(const ModelParams<float>&, const float*,
                                              const SlotMask*, const float*, int,
                                              TrainingWorkspace<float>&, ModelParams<float>*,
                                              float*);
extern template double LossAndGradients<double>(const ModelParams<double>&, const float*,
                                                const SlotMask*, const float*, int,
                                                TrainingWorkspace<double>&, ModelParams<double>*,
                                                float*);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_TRAINING_MODEL_GRADIENTS_H_
