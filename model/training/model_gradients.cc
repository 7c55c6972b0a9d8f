#include "model/training/model_gradients.h"

#include <algorithm>
#include <utility>

#include "model/core/architecture.h"
#include "model/core/scene_layout.h"
#include "model/layers/conv2x2.h"
#include "model/layers/leaky_relu.h"
#include "model/layers/linear.h"
#include "model/layers/lstm.h"
#include "model/training/param_tensors.h"

namespace trajpred {

template <typename T>
T LossAndGradients(const ModelParams<T>& p, const float* scenes, const SlotMask* masks,
                   const float* futures, int n, TrainingWorkspace<T>& ws, ModelParams<T>* grads,
                   float* pred_out) {
  const ArchitectureTraits traits = TraitsOf(p.arch);
  const T slope = static_cast<T>(kLeakySlope);
  const int slots = traits.encodes_all_slots ? kSlots : 1;
  const int eh = kEncoderHidden;
  const int dh = kDecoderHidden;
  const bool interaction = traits.has_cnn || traits.has_fc_interaction;

  // The sequences the encoder runs, as in the served forward pass: with every slot present,
  // q = scene · slots + slot; with empty slots, only the present ones, the n egos first
  // (q = scene), then the present neighbours in (scene, slot) order, ws.cell_of[q] naming each
  // one's grid cell. Either way the ego of scene s is at ego_offset + s · ego_stride.
  const bool masked = traits.encodes_all_slots && masks != nullptr &&
                      std::any_of(masks, masks + n, [](SlotMask m) { return m != kAllSlots; });
  ws.cell_of.clear();
  if (masked) {
    for (int s = 0; s < n; ++s) ws.cell_of.push_back(s * kSlots + kEgoSlot);
    for (int s = 0; s < n; ++s) {
      for (int slot = 0; slot < kSlots; ++slot) {
        if (slot != kEgoSlot && SlotPresent(masks[s], slot))
          ws.cell_of.push_back(s * kSlots + slot);
      }
    }
  }
  const int seqs = masked ? static_cast<int>(ws.cell_of.size()) : slots * n;
  const bool egos_first = masked || slots == 1;
  const int ego_offset = (egos_first ? 0 : kEgoSlot) * eh;
  const int ego_stride = (egos_first ? 1 : slots) * eh;

  // Encoder input, column (step t, sequence q) at t · seqs + q.
  ws.x.resize(kCoords, kHistoryPoints * seqs);
  for (int q = 0; q < seqs; ++q) {
    const int s = masked ? ws.cell_of[q] / kSlots : q / slots;
    const int slot = masked ? ws.cell_of[q] % kSlots : slots == 1 ? kEgoSlot : q % slots;
    for (int t = 0; t < kHistoryPoints; ++t) {
      const float* point = scenes + static_cast<size_t>(s) * kSceneFloats + SceneIndex(slot, t, 0);
      ws.x(0, t * seqs + q) = static_cast<T>(point[0]);
      ws.x(1, t * seqs + q) = static_cast<T>(point[1]);
    }
  }
  ws.emb.resize(kEmbedding, kHistoryPoints * seqs);
  LinearForward<T>(p.emb, ws.x, ws.emb);
  LeakyReluInPlace<T>(ws.emb, slope);
  ws.enc_gin.resize(4 * eh, kHistoryPoints * seqs);
  LstmInputProjection<T>(p.enc, ws.emb, ws.enc_gin);
  ws.enc_gates.resize(4 * eh, kHistoryPoints * seqs);
  ws.enc_c.resize(eh, kHistoryPoints * seqs);
  ws.enc_h.resize(eh, kHistoryPoints * seqs);
  for (int t = 0; t < kHistoryPoints; ++t) {
    const int prev = (t == 0 ? 0 : t - 1) * seqs;
    LstmStep<T>(p.enc, ws.enc_gin.middleCols(t * seqs, seqs), ws.enc_h.middleCols(prev, seqs),
                ws.enc_c.middleCols(prev, seqs), t == 0, ws.enc_gates.middleCols(t * seqs, seqs),
                ws.enc_c.middleCols(t * seqs, seqs), ws.enc_h.middleCols(t * seqs, seqs));
  }
  const int last = (kHistoryPoints - 1) * seqs;  // the encodings: columns q of the last step
  const T* encodings = ws.enc_h.data() + static_cast<Eigen::Index>(last) * eh;

  // Decoder input z = [N; E], as in the served forward pass.
  ws.z.resize(traits.decoder_input, n);
  const int ego_row = interaction ? kInteractionFeatures : 0;
  MatrixT<T>* hidden = nullptr;
  if (interaction) {
    // The nine encodings of each scene in slot order, an empty slot's zero (as LeakyReLU keeps it).
    if (masked) {
      ws.enc_act.setZero(eh, kSlots * n);
      for (int q = 0; q < seqs; ++q) ws.enc_act.col(ws.cell_of[q]) = ws.enc_h.col(last + q);
    } else {
      ws.enc_act = ws.enc_h.middleCols(last, seqs);
    }
    LeakyReluInPlace<T>(ws.enc_act, slope);
    if (traits.has_cnn) {
      ws.patches.resize(4 * eh, 4 * n);
      Conv2x2Im2Col<T>(ws.enc_act, 3, 3, ws.patches);
      ws.conv1.resize(kConv1Channels, 4 * n);
      LinearForward<T>(p.conv1, ws.patches, ws.conv1);
      LeakyReluInPlace<T>(ws.conv1, slope);
      ws.conv2.resize(kConv2Channels, n);
      LinearForward<T>(
          p.conv2, Eigen::Map<const MatrixT<T>>(ws.conv1.data(), 4 * kConv1Channels, n), ws.conv2);
      LeakyReluInPlace<T>(ws.conv2, slope);
      hidden = &ws.conv2;
    } else {
      ws.fc_i.resize(p.fc_i.out(), n);
      LinearForward<T>(p.fc_i, Eigen::Map<const MatrixT<T>>(ws.enc_act.data(), kSlots * eh, n),
                       ws.fc_i);
      LeakyReluInPlace<T>(ws.fc_i, slope);
      hidden = &ws.fc_i;
    }
    LinearForward<T>(p.fc_n, *hidden, ws.z.topRows(kInteractionFeatures));
    LeakyReluInPlace<T>(ws.z.topRows(kInteractionFeatures), slope);
  }
  ConstStridedMap<T> ego_h(encodings + ego_offset, eh, n, Eigen::OuterStride<>(ego_stride));
  if (traits.has_ego_channel) {
    LinearForward<T>(p.fc_e, ego_h, ws.z.middleRows(ego_row, kEgoFeatures));
    LeakyReluInPlace<T>(ws.z.middleRows(ego_row, kEgoFeatures), slope);
  }

  // Decoder: the same projected input at every step; columns (step t, scene s) at t · n + s.
  ws.dec_gin.resize(4 * dh, n);
  LstmInputProjection<T>(p.dec, ws.z, ws.dec_gin);
  ws.dec_gates.resize(4 * dh, kFuturePoints * n);
  ws.dec_c.resize(dh, kFuturePoints * n);
  ws.dec_h.resize(dh, kFuturePoints * n);
  for (int t = 0; t < kFuturePoints; ++t) {
    const int prev = (t == 0 ? 0 : t - 1) * n;
    LstmStep<T>(p.dec, ws.dec_gin, ws.dec_h.middleCols(prev, n), ws.dec_c.middleCols(prev, n),
                t == 0, ws.dec_gates.middleCols(t * n, n), ws.dec_c.middleCols(t * n, n),
                ws.dec_h.middleCols(t * n, n));
  }
  ws.pred.resize(kCoords, kFuturePoints * n);
  LinearForward<T>(p.out, ws.dec_h, ws.pred);

  // Loss 20·dx² + 0.5·dy², mean over the n · 10 points, and its gradient.
  const double points = static_cast<double>(n) * kFuturePoints;
  ws.d_pred.resize(kCoords, kFuturePoints * n);
  double loss = 0;
  for (int t = 0; t < kFuturePoints; ++t) {
    for (int s = 0; s < n; ++s) {
      const float* truth = futures + static_cast<size_t>(s) * kFutureFloats + FutureIndex(t, 0);
      const T dx = ws.pred(0, t * n + s) - static_cast<T>(truth[0]);
      const T dy = ws.pred(1, t * n + s) - static_cast<T>(truth[1]);
      loss +=
          kLossWeightX * static_cast<double>(dx * dx) + kLossWeightY * static_cast<double>(dy * dy);
      ws.d_pred(0, t * n + s) = static_cast<T>(2 * kLossWeightX / points) * dx;
      ws.d_pred(1, t * n + s) = static_cast<T>(2 * kLossWeightY / points) * dy;
      if (pred_out != nullptr) {
        float* out = pred_out + static_cast<size_t>(s) * kFutureFloats + FutureIndex(t, 0);
        out[0] = static_cast<float>(ws.pred(0, t * n + s));
        out[1] = static_cast<float>(ws.pred(1, t * n + s));
      }
    }
  }
  loss /= points;
  if (grads == nullptr) return static_cast<T>(loss);

  // ---- Backward, in the reverse order of the forward pass above.
  if (grads->arch != p.arch || grads->emb.weight.size() != p.emb.weight.size()) {
    *grads = ZerosLike(p);
  } else {
    SetZero(*grads);
  }
  ModelParams<T>& g = *grads;
  ws.d_dec_h.resize(dh, kFuturePoints * n);
  LinearBackward<T>(p.out, ws.dec_h, ws.d_pred, g.out, ws.d_dec_h);

  ws.d_dec_gates.resize(4 * dh, kFuturePoints * n);
  ws.d_dec_c.setZero(dh, n);
  ws.d_dec_dh.resize(dh, n);
  ws.d_dec_dh_prev.resize(dh, n);
  for (int t = kFuturePoints - 1; t >= 0; --t) {
    const int prev = (t == 0 ? 0 : t - 1) * n;
    ws.d_dec_dh = ws.d_dec_h.middleCols(t * n, n);
    if (t < kFuturePoints - 1) ws.d_dec_dh += ws.d_dec_dh_prev;
    LstmStepBackward<T>(p.dec, ws.dec_gates.middleCols(t * n, n), ws.dec_h.middleCols(prev, n),
                        ws.dec_c.middleCols(prev, n), ws.dec_c.middleCols(t * n, n), t == 0,
                        ws.d_dec_dh, ws.d_dec_c, ws.d_dec_gates.middleCols(t * n, n),
                        ws.d_dec_dh_prev, g.dec);
  }
  // The repeated input: its gradient is the sum over the steps.
  ws.d_dec_gin = ws.d_dec_gates.middleCols(0, n);
  for (int t = 1; t < kFuturePoints; ++t) ws.d_dec_gin += ws.d_dec_gates.middleCols(t * n, n);
  ws.d_z.resize(traits.decoder_input, n);
  LstmInputProjectionBackward<T>(p.dec, ws.z, ws.d_dec_gin, g.dec, ws.d_z);

  // ∂loss/∂(encoder's last h), column q = scene · slots + slot.
  ws.d_enc_dh.setZero(eh, seqs);
  if (interaction) {
    LeakyReluBackwardInPlace<T>(ws.z.topRows(kInteractionFeatures),
                                ws.d_z.topRows(kInteractionFeatures), slope);
    ws.d_hidden.resize(hidden->rows(), n);
    LinearBackward<T>(p.fc_n, *hidden, ws.d_z.topRows(kInteractionFeatures), g.fc_n, ws.d_hidden);
    LeakyReluBackwardInPlace<T>(*hidden, ws.d_hidden, slope);
    ws.d_enc_act.resize(eh, kSlots * n);
    if (traits.has_cnn) {
      ws.d_conv1.resize(kConv1Channels, 4 * n);
      LinearBackward<T>(
          p.conv2, Eigen::Map<const MatrixT<T>>(ws.conv1.data(), 4 * kConv1Channels, n),
          ws.d_hidden, g.conv2, Eigen::Map<MatrixT<T>>(ws.d_conv1.data(), 4 * kConv1Channels, n));
      LeakyReluBackwardInPlace<T>(ws.conv1, ws.d_conv1, slope);
      ws.d_patches.resize(4 * eh, 4 * n);
      LinearBackward<T>(p.conv1, ws.patches, ws.d_conv1, g.conv1, ws.d_patches);
      ws.d_enc_act.setZero();
      Conv2x2Col2ImAdd<T>(ws.d_patches, 3, 3, ws.d_enc_act);
    } else {
      LinearBackward<T>(p.fc_i, Eigen::Map<const MatrixT<T>>(ws.enc_act.data(), kSlots * eh, n),
                        ws.d_hidden, g.fc_i,
                        Eigen::Map<MatrixT<T>>(ws.d_enc_act.data(), kSlots * eh, n));
    }
    LeakyReluBackwardInPlace<T>(ws.enc_act, ws.d_enc_act, slope);
    if (masked) {  // an empty slot's encoding is a constant: its gradient goes nowhere
      for (int q = 0; q < seqs; ++q) ws.d_enc_dh.col(q) = ws.d_enc_act.col(ws.cell_of[q]);
    } else {
      ws.d_enc_dh = ws.d_enc_act;
    }
  }
  if (traits.has_ego_channel) {
    auto d_ego = ws.d_z.middleRows(ego_row, kEgoFeatures);
    LeakyReluBackwardInPlace<T>(ws.z.middleRows(ego_row, kEgoFeatures), d_ego, slope);
    LinearBackwardParams<T>(ego_h, d_ego, g.fc_e);
    StridedMap<T> d_ego_h(ws.d_enc_dh.data() + ego_offset, eh, n, Eigen::OuterStride<>(ego_stride));
    d_ego_h.noalias() += p.fc_e.weight.transpose() * d_ego;
  }

  ws.d_enc_gates.resize(4 * eh, kHistoryPoints * seqs);
  ws.d_enc_c.setZero(eh, seqs);
  ws.d_enc_dh_prev.resize(eh, seqs);
  for (int t = kHistoryPoints - 1; t >= 0; --t) {
    const int prev = (t == 0 ? 0 : t - 1) * seqs;
    if (t < kHistoryPoints - 1) std::swap(ws.d_enc_dh, ws.d_enc_dh_prev);
    LstmStepBackward<T>(p.enc, ws.enc_gates.middleCols(t * seqs, seqs),
                        ws.enc_h.middleCols(prev, seqs), ws.enc_c.middleCols(prev, seqs),
                        ws.enc_c.middleCols(t * seqs, seqs), t == 0, ws.d_enc_dh, ws.d_enc_c,
                        ws.d_enc_gates.middleCols(t * seqs, seqs), ws.d_enc_dh_prev, g.enc);
  }
  ws.d_emb.resize(kEmbedding, kHistoryPoints * seqs);
  LstmInputProjectionBackward<T>(p.enc, ws.emb, ws.d_enc_gates, g.enc, ws.d_emb);
  LeakyReluBackwardInPlace<T>(ws.emb, ws.d_emb, slope);
  LinearBackwardParams<T>(ws.x, ws.d_emb, g.emb);
  return static_cast<T>(loss);
}

template float LossAndGradients<float>(const ModelParams<float>&, const float*, const SlotMask*,
                                       const float*, int, TrainingWorkspace<float>&,
                                       ModelParams<float>*, float*);
template double LossAndGradients<double>(const ModelParams<double>&, const float*, const SlotMask*,
                                         const float*, int, TrainingWorkspace<double>&,
                                         ModelParams<double>*, float*);

}  // namespace trajpred
