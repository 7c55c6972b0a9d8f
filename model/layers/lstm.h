// One-layer LSTM as PyTorch defines it (gate order i, f, g, o; two biases), split into an input
// projection over all time steps at once and a recurrent step, so that callers can batch the
// projection (encoder) or compute it once for a repeated input (decoder).
//
//   gates = W_ih x_t + b_ih + b_hh + W_hh h_{t-1}
//   i, f, o = σ(gates_i, gates_f, gates_o);  g = tanh(gates_g)
//   c_t = f ∘ c_{t-1} + i ∘ g;  h_t = o ∘ tanh(c_t)
//
// The step keeps the activated gates in `gates`: inference reuses one buffer per step, training
// keeps one per step as the cache its backward pass needs.
#ifndef TRAJPRED_MODEL_LAYERS_LSTM_H_
#define TRAJPRED_MODEL_LAYERS_LSTM_H_

#include "model/layers/tensor_types.h"

namespace trajpred {

template <typename T>
struct LstmParams {
  MatrixT<T> w_ih;  // 4H × in
  MatrixT<T> w_hh;  // 4H × H
  VectorT<T> b_ih;  // 4H
  VectorT<T> b_hh;  // 4H

  int in() const { return static_cast<int>(w_ih.cols()); }
  int hidden() const { return static_cast<int>(w_hh.cols()); }
};

// gin (4H × n) = W_ih x (in × n) + b_ih + b_hh, for any number of (sample, step) columns.
template <typename T>
void LstmInputProjection(const LstmParams<T>& p, const ConstMatRef<T>& x, MatRef<T> gin) {
  gin.noalias() = p.w_ih * x;
  // Column by column, the bias sum stays a lazy expression (colwise() would allocate it).
  for (Eigen::Index j = 0; j < gin.cols(); ++j) gin.col(j) += p.b_ih + p.b_hh;
}

// One step for n samples. `first` means a zero initial state: h_prev and c_prev are not read.
// h may alias h_prev and c may alias c_prev (the recurrent product is done before either is
// written); gates must alias neither.
template <typename T>
void LstmStep(const LstmParams<T>& p, const ConstMatRef<T>& gin, const ConstMatRef<T>& h_prev,
              const ConstMatRef<T>& c_prev, bool first, MatRef<T> gates, MatRef<T> c,
              MatRef<T> h) {
  const int hid = p.hidden();
  if (first) {
    gates = gin;
  } else {
    gates = gin;
    gates.noalias() += p.w_hh * h_prev;
  }
  gates.topRows(2 * hid).array() = gates.topRows(2 * hid).array().logistic();
  gates.middleRows(2 * hid, hid).array() = gates.middleRows(2 * hid, hid).array().tanh();
  gates.bottomRows(hid).array() = gates.bottomRows(hid).array().logistic();
  const auto i = gates.topRows(hid).array();
  const auto f = gates.middleRows(hid, hid).array();
  const auto g = gates.middleRows(2 * hid, hid).array();
  const auto o = gates.bottomRows(hid).array();
  if (first) {
    c.array() = i * g;
  } else {
    c.array() = f * c_prev.array() + i * g;
  }
  h.array() = o * c.array().tanh();
}

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_LAYERS_LSTM_H_
