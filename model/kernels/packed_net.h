// A network's weights packed in the layout the forward kernels read, as plain pointers and
// sizes, and the kernels' entry points for each instruction set. This header is included by
// the kernel translation units compiled with AVX2 flags, so it holds declarations only: no
// inline code that the baseline path could end up sharing (see forward_kernel.inc).
//
// Layouts, for a kernel vector of `lanes` floats:
//   PackedLinear  rows padded to a multiple of lanes, in panels of `lanes` rows; panel p holds
//                 weight[p·in·lanes + k·lanes + l] = W(p·lanes + l, k), bias[p·lanes + l].
//   PackedLstm    hidden units in blocks of `lanes`; block b holds the four gates (i, f, g, o)
//                 of its units side by side for each input k:
//                 weight[((b·in + k)·4 + gate)·lanes + l] = W(gate·H + b·lanes + l, k),
//                 and bias[(b·4 + gate)·lanes + l] the sum of both biases; the rows of the
//                 σ gates (i, f, o) are halved, since σ(x) is computed as (1 + tanh(x/2)) / 2.
//                 The encoder's input
//                 is [x_t, h_{t−1}] (W_ih and W_hh side by side, one product per step); the
//                 decoder's is h_{t−1} alone, its constant input projection being a
//                 PackedLinear whose rows are in the same gate-interleaved order.
//   bf16          (weight_bf16, for the bf16 kernel) the same layouts with the inputs taken two
//                 at a time: where fp32 holds one vector of lanes weights for input k, bf16
//                 holds one vector of 2·lanes for inputs 2j and 2j + 1, lane l's pair side by
//                 side (element 2l for input 2j, 2l + 1 for 2j + 1), an odd count of inputs
//                 padded with a zero weight. Each weight is rounded to the nearest bf16 (even
//                 on a tie); such a layer has no fp32 weights (weight is null).
#ifndef TRAJPRED_MODEL_KERNELS_PACKED_NET_H_
#define TRAJPRED_MODEL_KERNELS_PACKED_NET_H_

#include <cstddef>
#include <cstdint>

#include "model/core/scene_layout.h"

namespace trajpred::kernels {

struct PackedLinear {
  const float* weight = nullptr;
  const std::uint16_t* weight_bf16 = nullptr;  // bf16 bits
  const float* bias = nullptr;
  int in = 0;
  int out = 0;         // rows of the layer
  int out_padded = 0;  // rows held, a multiple of lanes
};

struct PackedLstm {
  const float* weight = nullptr;
  const std::uint16_t* weight_bf16 = nullptr;  // bf16 bits
  const float* bias = nullptr;  // null for the decoder (its input projection holds the biases)
  int in = 0;                   // columns of weight: input (+ hidden for the encoder)
  int hidden = 0;
  // With weight_bf16: its first fp32_in inputs are in `weight` (the layout above for fp32_in
  // inputs), the others in weight_bf16 (for in − fp32_in inputs). Zero otherwise.
  int fp32_in = 0;
};

struct PackedNet {
  int lanes = 0;  // the kernel vector width the weights were packed for
  bool encodes_all_slots = false;
  bool has_ego_channel = false;
  bool has_cnn = false;
  bool has_fc_interaction = false;
  int decoder_input = 0;
  PackedLinear emb, fc_e, conv1, conv2, fc_i, fc_n;
  PackedLstm enc;
  PackedLinear dec_input;  // W_ih z + b_ih + b_hh, rows gate-interleaved as in PackedLstm
  PackedLstm dec;
  PackedLinear out;
};

// One instruction set's kernels. Forward predicts n scenes (scene_layout.h) into futures using
// scratch, which must hold ScratchFloats(net, n) floats and start on a 64-byte boundary; it
// allocates nothing. masks is null (every slot present) or holds n masks with the ego's bit:
// an empty slot's encoder is not run and its encoding is zero. The net must have been packed
// for that set's kLanes.
namespace baseline {  // SSE2, which every x86-64 CPU has
extern const int kLanes;
std::size_t ScratchFloats(const PackedNet& net, int n);
void Forward(const PackedNet& net, const float* scenes, const SlotMask* masks, int n,
             float* futures, float* scratch);
}  // namespace baseline

namespace avx2 {  // AVX2 and FMA
extern const int kLanes;
std::size_t ScratchFloats(const PackedNet& net, int n);
void Forward(const PackedNet& net, const float* scenes, const SlotMask* masks, int n,
             float* futures, float* scratch);
}  // namespace avx2

namespace avx512 {  // AVX-512F (which includes FMA)
extern const int kLanes;
std::size_t ScratchFloats(const PackedNet& net, int n);
void Forward(const PackedNet& net, const float* scenes, const SlotMask* masks, int n,
             float* futures, float* scratch);
}  // namespace avx512

// AVX-512F with AVX512_BF16: every layer but the embedding in bf16 (forward_kernel.inc), over a
// net whose other layers hold weight_bf16 alone.
namespace avx512bf16 {
extern const int kLanes;
std::size_t ScratchFloats(const PackedNet& net, int n);
void Forward(const PackedNet& net, const float* scenes, const SlotMask* masks, int n,
             float* futures, float* scratch);
}  // namespace avx512bf16

}  // namespace trajpred::kernels

#endif  // TRAJPRED_MODEL_KERNELS_PACKED_NET_H_
