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

// The gradients of LinearForward for the y = W x + b it computed from x: accumulates
// dW += dy xᵀ and db += Σ_columns dy into `grad` (which the caller zeroes once per batch).
template <typename T>
void LinearBackwardParams(const ConstMatRef<T>& x, const ConstMatRef<T>& dy,
                          LinearParams<T>& grad) {
  grad.weight.noalias() += dy * x.transpose();
  grad.bias += dy.rowwise().sum();
}

// LinearBackwardParams, and the input gradient dx (in × n) = Wᵀ dy, overwritten.
template <typename T>
void LinearBackward(const LinearParams<T>& p, const ConstMatRef<T>& x, const ConstMatRef<T>& dy,
                    LinearParams<T>& grad, MatRef<T> dx) {
  LinearBackwardParams<T>(x, dy, grad);
  dx.noalias() = p.weight.transpose() * dy;
}

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_LAYERS_LINEAR_H_
