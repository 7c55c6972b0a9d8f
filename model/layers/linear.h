// Linear layer y = W x + b (PyTorch nn.Linear: weight is out × in), one column per sample.
#ifndef TRAJPRED_MODEL_LAYERS_LINEAR_H_
#define TRAJPRED_MODEL_LAYERS_LINEAR_H_

#include "model/layers/tensor_types.h"

namespace trajpred {

template <typename T>
struct LinearParams {
  MatrixT<T> weight;  // out × in
  VectorT<T> bias;    // out

  int in() const { return static_cast<int>(weight.cols()); }
  int out() const { return static_cast<int>(weight.rows()); }
};

// y (out × n) = W x (in × n) + b. y must not alias x.
template <typename T>
void LinearForward(const LinearParams<T>& p, const ConstMatRef<T>& x, MatRef<T> y) {
  y.noalias() = p.weight * x;
  y.colwise() += p.bias;
}

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_LAYERS_LINEAR_H_
