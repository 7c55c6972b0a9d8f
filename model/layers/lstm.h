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
              const ConstMatRef<T>& c_prev, bool first, MatRef<T> gates, MatRef<T> c, MatRef<T> h) {
  const int hid = p.hidden();
  if (first) {
    gates = gin;
  } else {
    gates = gin;
    gates.noalias() += p.w_hh * h_prev;
  }
  // σ(x) = (1 + tanh(x/2)) / 2: Eigen's vectorised tanh is a rational function, cheaper than
  // its logistic, which falls back to exp wherever a gate is below −9 (saturated gates are common).
  const T half(0.5);
  gates.topRows(2 * hid).array() = half + half * (half * gates.topRows(2 * hid).array()).tanh();
  gates.middleRows(2 * hid, hid).array() = gates.middleRows(2 * hid, hid).array().tanh();
  gates.bottomRows(hid).array() = half + half * (half * gates.bottomRows(hid).array()).tanh();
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

// Backward through one LstmStep, given what that step read and kept (its activated gates, its
// c, and the h_prev/c_prev it was given; not read when `first`). On entry dh is ∂L/∂h_t (from
// the step's output and the next step) and dc is ∂L/∂c_t from the next step (zero at the
// last step). On return dgates is ∂L/∂(pre-activation gates) = ∂L/∂gin of this step, dc is
// ∂L/∂c_{t-1}, dh_prev = W_hhᵀ dgates is ∂L/∂h_{t-1} from the recurrence (left untouched when
// `first`), and grad.w_hh has accumulated dgates h_prevᵀ. The biases and W_ih get their
// gradients in LstmInputProjectionBackward from the dgates of all steps. dh_prev must not
// alias dh.
template <typename T>
void LstmStepBackward(const LstmParams<T>& p, const ConstMatRef<T>& gates,
                      const ConstMatRef<T>& h_prev, const ConstMatRef<T>& c_prev,
                      const ConstMatRef<T>& c, bool first, const ConstMatRef<T>& dh, MatRef<T> dc,
                      MatRef<T> dgates, MatRef<T> dh_prev, LstmParams<T>& grad) {
  const int hid = p.hidden();
  const auto i = gates.topRows(hid).array();
  const auto f = gates.middleRows(hid, hid).array();
  const auto g = gates.middleRows(2 * hid, hid).array();
  const auto o = gates.bottomRows(hid).array();
  const auto tanh_c = c.array().tanh();
  dgates.bottomRows(hid).array() = dh.array() * tanh_c * o * (T(1) - o);
  dc.array() += dh.array() * o * (T(1) - tanh_c * tanh_c);
  dgates.topRows(hid).array() = dc.array() * g * i * (T(1) - i);
  dgates.middleRows(2 * hid, hid).array() = dc.array() * i * (T(1) - g * g);
  if (first) {
    dgates.middleRows(hid, hid).setZero();
    dc.setZero();
    return;
  }
  dgates.middleRows(hid, hid).array() = dc.array() * c_prev.array() * f * (T(1) - f);
  dc.array() *= f;
  grad.w_hh.noalias() += dgates * h_prev.transpose();
  dh_prev.noalias() = p.w_hh.transpose() * dgates;
}

// Backward through LstmInputProjection for the dgin (4H × n) of all its columns: accumulates
// dW_ih += dgin xᵀ and both biases += Σ dgin into grad, and writes dx = W_ihᵀ dgin unless
// dx is empty (0 columns: the input needs no gradient).
template <typename T>
void LstmInputProjectionBackward(const LstmParams<T>& p, const ConstMatRef<T>& x,
                                 const ConstMatRef<T>& dgin, LstmParams<T>& grad, MatRef<T> dx) {
  grad.w_ih.noalias() += dgin * x.transpose();
  const VectorT<T> db = dgin.rowwise().sum();
  grad.b_ih += db;
  grad.b_hh += db;
  if (dx.cols() > 0) dx.noalias() = p.w_ih.transpose() * dgin;
}

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_LAYERS_LSTM_H_
