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

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_LAYERS_LEAKY_RELU_H_
