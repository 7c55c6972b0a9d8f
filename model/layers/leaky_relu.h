// LeakyReLU, applied in place: y = x for x > 0, slope · x otherwise (slope < 1).
#ifndef TRAJPRED_MODEL_LAYERS_LEAKY_RELU_H_
#define TRAJPRED_MODEL_LAYERS_LEAKY_RELU_H_

#include "model/layers/tensor_types.h"

namespace trajpred {

// For 0 < slope < 1, max(x, slope·x) is the LeakyReLU and vectorises without a branch.
template <typename T>
void LeakyReluInPlace(MatRef<T> x, T slope) {
  x.array() = x.array().max(slope * x.array());
}

// Backward through LeakyReluInPlace, given its output y (y > 0 exactly where the input was, as
// slope > 0): dy becomes dx = dy where y > 0, slope · dy elsewhere (PyTorch's choice at 0).
template <typename T>
void LeakyReluBackwardInPlace(const ConstMatRef<T>& y, MatRef<T> dy, T slope) {
  dy.array() = (y.array() > T(0)).select(dy.array(), slope * dy.array());
}

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_LAYERS_LEAKY_RELU_H_
