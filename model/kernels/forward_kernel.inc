// The forward pass over packed weights (packed_net.h), written once and compiled once per
// instruction set: forward_baseline.cc (SSE2), forward_avx2.cc (AVX2 + FMA, built with
// -mavx2 -mfma), forward_avx512.cc (AVX-512F, built with -mavx512f) and forward_avx512bf16.cc
// (AVX-512F with bf16 products, built with -mavx512f -mavx512bf16) include this file after
// defining TRAJPRED_KERNEL_NS, and TRAJPRED_KERNEL_AVX2 or TRAJPRED_KERNEL_AVX512 (and, for the
// last, TRAJPRED_KERNEL_BF16).
//
// The bf16 kernel runs the products on weights held in bf16 and rounds each product's input
// column to bf16 (round to nearest even) just before the product, which sums pairs of
// products in fp32 (VDPBF16PS); everything else (biases, accumulators, σ/tanh, the cell state)
// stays fp32. Three products keep fp32 because they carry positions in feet, where bf16's
// 8-bit significand resolves only 1 ft between 128 and 256 ft: the embedding (of the raw
// positions), the encoder's input product (of the embedding, linear in the positions, whose
// step-to-step differences are the speeds) and `out` (the answer itself). Together they are a
// small part of the work: two inputs per embedding row, 16 of the encoder's 48 inputs, and
// one panel of `out` against the decoder's sixteen.
//
// Everything here is in that per-set namespace and, apart from the entry points, in an
// anonymous namespace, and the file includes nothing with inline code: a function compiled
// with AVX2 flags must never be an inline or template symbol the baseline path also uses, or
// the linker could keep the AVX2 copy for both (tests/model/isa_symbols_test.py checks the
// binaries).
//
// Activations are one contiguous column of features per sample (or per sequence); each layer
// is a product of its packed panels with a few columns at once, the accumulators held in
// registers: an LSTM step computes a block of hidden units' four gates for a few sequences
// and finishes them (biases, σ/tanh, cell and hidden update) before storing anything.
#include <immintrin.h>

#include <cstddef>
#include <cstdint>

#include "model/core/scene_layout.h"
#include "model/kernels/packed_net.h"

#ifndef TRAJPRED_KERNEL_NS
#error "define TRAJPRED_KERNEL_NS before including forward_kernel.inc"
#endif

namespace trajpred::kernels::TRAJPRED_KERNEL_NS {
namespace {

#if defined(TRAJPRED_KERNEL_BF16) && !defined(TRAJPRED_KERNEL_AVX512)
#error "the bf16 kernel is an AVX-512 kernel"
#endif

#if defined(TRAJPRED_KERNEL_AVX512)
using V = __m512;
constexpr int kL = 16;
inline V Load(const float* p) { return _mm512_loadu_ps(p); }
inline void Store(float* p, V v) { _mm512_storeu_ps(p, v); }
inline V Set1(float f) { return _mm512_set1_ps(f); }
inline V Broadcast(const float* p) { return _mm512_set1_ps(*p); }
inline V Add(V a, V b) { return _mm512_add_ps(a, b); }
inline V Sub(V a, V b) { return _mm512_sub_ps(a, b); }
inline V Mul(V a, V b) { return _mm512_mul_ps(a, b); }
inline V MulAdd(V a, V b, V c) { return _mm512_fmadd_ps(a, b, c); }
inline V Reciprocal(V a) { return _mm512_rcp14_ps(a); }  // 14 bits
inline V Max(V a, V b) { return _mm512_max_ps(a, b); }
inline V Min(V a, V b) { return _mm512_min_ps(a, b); }
constexpr float kTanhClamp = 7.99881172180175781f;
// Sequences per LSTM tile: 4 gates × 3 accumulators of the 32 registers; the nine slots of a
// scene are three tiles.
constexpr int kLstmCols = 3;
#elif defined(TRAJPRED_KERNEL_AVX2)
using V = __m256;
constexpr int kL = 8;
inline V Load(const float* p) { return _mm256_loadu_ps(p); }
inline void Store(float* p, V v) { _mm256_storeu_ps(p, v); }
inline V Set1(float f) { return _mm256_set1_ps(f); }
inline V Broadcast(const float* p) { return _mm256_broadcast_ss(p); }
inline V Add(V a, V b) { return _mm256_add_ps(a, b); }
inline V Sub(V a, V b) { return _mm256_sub_ps(a, b); }
inline V Mul(V a, V b) { return _mm256_mul_ps(a, b); }
inline V MulAdd(V a, V b, V c) { return _mm256_fmadd_ps(a, b, c); }
inline V Reciprocal(V a) { return _mm256_rcp_ps(a); }  // 12 bits
inline V Max(V a, V b) { return _mm256_max_ps(a, b); }
inline V Min(V a, V b) { return _mm256_min_ps(a, b); }
// Eigen's clamp for its FMA build, where the rational tanh first reaches 1.
constexpr float kTanhClamp = 7.99881172180175781f;
// Sequences per LSTM tile: 4 gates × 2 accumulators and 2 broadcasts leave registers spare.
constexpr int kLstmCols = 2;
#else
using V = __m128;
constexpr int kL = 4;
inline V Load(const float* p) { return _mm_loadu_ps(p); }
inline void Store(float* p, V v) { _mm_storeu_ps(p, v); }
inline V Set1(float f) { return _mm_set1_ps(f); }
inline V Broadcast(const float* p) { return _mm_load1_ps(p); }
inline V Add(V a, V b) { return _mm_add_ps(a, b); }
inline V Sub(V a, V b) { return _mm_sub_ps(a, b); }
inline V Mul(V a, V b) { return _mm_mul_ps(a, b); }
inline V MulAdd(V a, V b, V c) { return _mm_add_ps(_mm_mul_ps(a, b), c); }
inline V Reciprocal(V a) { return _mm_rcp_ps(a); }  // 12 bits
inline V Max(V a, V b) { return _mm_max_ps(a, b); }
inline V Min(V a, V b) { return _mm_min_ps(a, b); }
constexpr float kTanhClamp = 7.90531110763549805f;
constexpr int kLstmCols = 2;  // SSE2 has no FMA: a product needs a register of its own
#endif

constexpr float kLeakySlope = 0.1f;  // docs/MODEL.md; the kernels test holds it to the layers'

// max(x, slope·x) is LeakyReLU for 0 < slope < 1.
inline V LeakyRelu(V x) { return Max(x, Mul(Set1(kLeakySlope), x)); }

// Eigen 3.4's rational tanh (generic_fast_tanh_float): a few ulps in [−8, 8], ±1 beyond. The
// division is a reciprocal estimate refined by one Newton step (relative error about 2·10⁻⁷,
// against a division's latency of 10+ cycles and its one divider), and near 0 the quotient is
// used as is (Eigen switches to x below 4·10⁻⁴, where they differ by 1.3·10⁻⁷ relative).
inline V Tanh(V a) {
  // min and max return their second operand when either is NaN: a NaN input stays NaN.
  const V x = Max(Set1(-kTanhClamp), Min(Set1(kTanhClamp), a));
  const V x2 = Mul(x, x);
  V p = MulAdd(x2, Set1(-2.76076847742355e-16f), Set1(2.00018790482477e-13f));
  p = MulAdd(x2, p, Set1(-8.60467152213735e-11f));
  p = MulAdd(x2, p, Set1(5.12229709037114e-08f));
  p = MulAdd(x2, p, Set1(1.48572235717979e-05f));
  p = MulAdd(x2, p, Set1(6.37261928875436e-04f));
  p = MulAdd(x2, p, Set1(4.89352455891786e-03f));
  p = Mul(x, p);
  V q = MulAdd(x2, Set1(1.19825839466702e-06f), Set1(1.18534705686654e-04f));
  q = MulAdd(x2, q, Set1(2.26843463243900e-03f));
  q = MulAdd(x2, q, Set1(4.89352518554385e-03f));
  const V r = Reciprocal(q);
  const V refined = MulAdd(r, Sub(Set1(1.0f), Mul(q, r)), r);
  return Mul(p, refined);
}

// σ(x) = (1 + tanh(x/2)) / 2, as the layer code computes it, given x/2: the packed weights and
// biases of the σ gates are halved at packing (exactly: a power of two), saving the product.
inline V SigmoidOfHalf(V half_x) {
  const V half = Set1(0.5f);
  return MulAdd(half, Tanh(half_x), half);
}

// Inputs per packed weight: one for fp32 weights, a pair for bf16 (packed_net.h).
template <typename W>
constexpr int kPerWeight = sizeof(float) / sizeof(W);

// acc + w·x over one packed weight vector: for fp32, x is a broadcast input; for bf16, x is a
// broadcast pair of bf16 inputs (a column of RoundToPairs) and w holds the matching pairs of
// weights, each lane summing its pair's two products.
inline V MulAddWeights(const float* w, V x, V acc) { return MulAdd(Load(w), x, acc); }
#if defined(TRAJPRED_KERNEL_BF16)
inline V MulAddWeights(const std::uint16_t* w, V x, V acc) {
  return _mm512_dpbf16_ps(acc, reinterpret_cast<__m512bh>(_mm512_loadu_si512(w)),
                          reinterpret_cast<__m512bh>(x));
}

// Elements [j, j + 16) of a column of `count`, zero past count.
inline V LoadPartial(const float* x, int j, int count) {
  const int left = count - j;
  if (left >= kL) return Load(x + j);
  const __mmask16 mask = left <= 0 ? 0 : static_cast<__mmask16>((1u << left) - 1);
  return _mm512_maskz_loadu_ps(mask, x + j);
}

// The bf16 kernel's columns: the first `count` inputs of each of `cols` columns x (stride xs)
// rounded to bf16 (to nearest even; a NaN stays NaN), two to a float slot so that a slot
// broadcasts as a pair: column c at pairs + c·PairStride(count), zero past count.
inline std::ptrdiff_t PairStride(int count) { return (count + 2 * kL - 1) / (2 * kL) * kL; }
void RoundToPairs(const float* x, std::ptrdiff_t xs, int count, int cols, float* pairs) {
  const std::ptrdiff_t stride = PairStride(count);
  for (int c = 0; c < cols; ++c) {
    const float* from = x + c * xs;
    float* to = pairs + c * stride;
    for (int j = 0; j < count; j += 2 * kL) {
      const __m512bh v =
          _mm512_cvtne2ps_pbh(LoadPartial(from, j + kL, count), LoadPartial(from, j, count));
      Store(to + j / 2, reinterpret_cast<V>(v));
    }
  }
}
#endif

// Rows [p0·kL, (p0 + R)·kL) of a linear layer with weights w (l.weight, or l.weight_bf16 over
// columns of RoundToPairs) for C columns: y[c·ys + r] = act(bias[r] + Σ_k W(r, k) x[c·xs + k]).
template <typename W, int R, int C>
inline void LinearTile(const PackedLinear& l, const W* weights, int p0, const float* x,
                       std::ptrdiff_t xs, float* y, std::ptrdiff_t ys, bool leaky) {
  const int steps = (l.in + kPerWeight<W> - 1) / kPerWeight<W>;
  const W* w = weights + static_cast<std::ptrdiff_t>(p0) * steps * kL * kPerWeight<W>;
  V acc[R][C];
  for (int r = 0; r < R; ++r) {
    const V b = Load(l.bias + (p0 + r) * kL);
    for (int c = 0; c < C; ++c) acc[r][c] = b;
  }
  for (int k = 0; k < steps; ++k) {
    V xk[C];
    for (int c = 0; c < C; ++c) xk[c] = Broadcast(x + c * xs + k);
    for (int r = 0; r < R; ++r) {
      const W* wr = w + (static_cast<std::ptrdiff_t>(r) * steps + k) * kL * kPerWeight<W>;
      for (int c = 0; c < C; ++c) acc[r][c] = MulAddWeights(wr, xk[c], acc[r][c]);
    }
  }
  for (int r = 0; r < R; ++r) {
    for (int c = 0; c < C; ++c) {
      Store(y + c * ys + (p0 + r) * kL, leaky ? LeakyRelu(acc[r][c]) : acc[r][c]);
    }
  }
}

template <typename W>
void LinearOver(const PackedLinear& l, const W* w, const float* x, std::ptrdiff_t xs, float* y,
                std::ptrdiff_t ys, int cols, bool leaky) {
  const int panels = l.out_padded / kL;
  int c = 0;
  for (; c + 4 <= cols; c += 4) {
    int p = 0;
    for (; p + 2 <= panels; p += 2) {
      LinearTile<W, 2, 4>(l, w, p, x + c * xs, xs, y + c * ys, ys, leaky);
    }
    for (; p < panels; ++p) LinearTile<W, 1, 4>(l, w, p, x + c * xs, xs, y + c * ys, ys, leaky);
  }
  // Single columns: enough panels at once to keep the multiply–add units busy.
  for (; c < cols; ++c) {
    int p = 0;
    for (; p + 8 <= panels; p += 8) {
      LinearTile<W, 8, 1>(l, w, p, x + c * xs, xs, y + c * ys, ys, leaky);
    }
    for (; p + 2 <= panels; p += 2) {
      LinearTile<W, 2, 1>(l, w, p, x + c * xs, xs, y + c * ys, ys, leaky);
    }
    for (; p < panels; ++p) LinearTile<W, 1, 1>(l, w, p, x + c * xs, xs, y + c * ys, ys, leaky);
  }
}

// A linear layer (with LeakyReLU if `leaky`) over `cols` columns; y holds out_padded rows.
// pairs is the bf16 kernel's scratch for the rounded columns (unused by the others).
void Linear(const PackedLinear& l, const float* x, std::ptrdiff_t xs, float* y, std::ptrdiff_t ys,
            int cols, bool leaky, float* pairs) {
#if defined(TRAJPRED_KERNEL_BF16)
  if (l.weight_bf16 != nullptr) {
    RoundToPairs(x, xs, l.in, cols, pairs);
    LinearOver(l, l.weight_bf16, pairs, PairStride(l.in), y, ys, cols, leaky);
    return;
  }
#else
  (void)pairs;
#endif
  LinearOver(l, l.weight, x, xs, y, ys, cols, leaky);
}

// The pre-activation gates of hidden blocks [b0, b0 + HB) for C sequences: the first `k_end`
// inputs of each sequence's column (the rest are a zero state) through the packed weights,
// plus either the packed bias or, when gin is given, each sequence's precomputed input
// projection. The inputs are x (stride xs) through w: l.weight, or for the bf16 kernel
// l.weight_bf16 over columns of RoundToPairs holding the inputs from l.fp32_in on, the first
// l.fp32_in being read from x32 (stride xs32) through l.weight. Not inlined: on its own the
// loop keeps every accumulator in a register, where inlined beside the nonlinearities (whose
// constants the compiler hoists) it spilled some.
template <typename W, int HB, int C>
__attribute__((noinline)) void GateSums(const PackedLstm& l, const W* weights, int b0, int k_end,
                                        const float* x, std::ptrdiff_t xs, const float* x32,
                                        std::ptrdiff_t xs32, const float* gin, std::ptrdiff_t gs,
                                        V (&out)[HB][4][C]) {
  constexpr int kVector = kL * kPerWeight<W>;  // a packed weight vector's elements
  const int first = kPerWeight<W> == 1 ? 0 : l.fp32_in;
  const int steps = (l.in - first + kPerWeight<W> - 1) / kPerWeight<W>;
  const int k_steps = k_end <= first ? 0 : (k_end - first + kPerWeight<W> - 1) / kPerWeight<W>;
  V acc[HB][4][C];
  for (int hb = 0; hb < HB; ++hb) {
    for (int g = 0; g < 4; ++g) {
      const int row = ((b0 + hb) * 4 + g) * kL;
      for (int c = 0; c < C; ++c) {
        acc[hb][g][c] = Load(gin == nullptr ? l.bias + row : gin + c * gs + row);
      }
    }
  }
  for (int k = 0; k < first && k < k_end; ++k) {
    V xk[C];
    for (int c = 0; c < C; ++c) xk[c] = Broadcast(x32 + c * xs32 + k);
    for (int hb = 0; hb < HB; ++hb) {
      const float* w = l.weight + ((static_cast<std::ptrdiff_t>(b0 + hb) * first + k) * 4) * kL;
      for (int g = 0; g < 4; ++g) {
        const V wg = Load(w + g * kL);
        for (int c = 0; c < C; ++c) acc[hb][g][c] = MulAdd(wg, xk[c], acc[hb][g][c]);
      }
    }
  }
  for (int k = 0; k < k_steps; ++k) {
    V xk[C];
    for (int c = 0; c < C; ++c) xk[c] = Broadcast(x + c * xs + k);
    for (int hb = 0; hb < HB; ++hb) {
      const W* w = weights + ((static_cast<std::ptrdiff_t>(b0 + hb) * steps + k) * 4) * kVector;
      for (int g = 0; g < 4; ++g) {
        for (int c = 0; c < C; ++c) {
          acc[hb][g][c] = MulAddWeights(w + g * kVector, xk[c], acc[hb][g][c]);
        }
      }
    }
  }
  for (int hb = 0; hb < HB; ++hb) {
    for (int g = 0; g < 4; ++g) {
      for (int c = 0; c < C; ++c) out[hb][g][c] = acc[hb][g][c];
    }
  }
}

// One LSTM step for hidden blocks [b0, b0 + HB) of C sequences: the gates (GateSums), then
// c ← f∘c + i∘g and h ← o∘tanh(c). c is updated in place; h goes to its own column.
template <typename W, int HB, int C>
inline void LstmTile(const PackedLstm& l, const W* weights, int b0, int k_end, const float* x,
                     std::ptrdiff_t xs, const float* x32, std::ptrdiff_t xs32, const float* gin,
                     std::ptrdiff_t gs, float* cell, std::ptrdiff_t cs, float* h,
                     std::ptrdiff_t hs) {
  V acc[HB][4][C];
  GateSums<W, HB, C>(l, weights, b0, k_end, x, xs, x32, xs32, gin, gs, acc);
  for (int hb = 0; hb < HB; ++hb) {
    for (int c = 0; c < C; ++c) {
      const V i = SigmoidOfHalf(acc[hb][0][c]);
      const V f = SigmoidOfHalf(acc[hb][1][c]);
      const V g = Tanh(acc[hb][2][c]);
      const V o = SigmoidOfHalf(acc[hb][3][c]);
      float* cp = cell + c * cs + (b0 + hb) * kL;
      const V next = Add(Mul(f, Load(cp)), Mul(i, g));
      Store(cp, next);
      Store(h + c * hs + (b0 + hb) * kL, Mul(o, Tanh(next)));
    }
  }
}

template <typename W>
void LstmOver(const PackedLstm& l, const W* w, int k_end, const float* x, std::ptrdiff_t xs,
              const float* x32, std::ptrdiff_t xs32, const float* gin, std::ptrdiff_t gs,
              float* cell, std::ptrdiff_t cs, float* h, std::ptrdiff_t hs, int cols) {
  const int blocks = l.hidden / kL;
  int c = 0;
  for (; c + kLstmCols <= cols; c += kLstmCols) {
    for (int b = 0; b < blocks; ++b) {
      LstmTile<W, 1, kLstmCols>(l, w, b, k_end, x + c * xs, xs, x32 + c * xs32, xs32,
                                gin == nullptr ? nullptr : gin + c * gs, gs, cell + c * cs, cs,
                                h + c * hs, hs);
    }
  }
  // Single sequences: two blocks at once, for eight independent accumulators.
  for (; c < cols; ++c) {
    int b = 0;
    for (; b + 2 <= blocks; b += 2) {
      LstmTile<W, 2, 1>(l, w, b, k_end, x + c * xs, xs, x32 + c * xs32, xs32,
                        gin == nullptr ? nullptr : gin + c * gs, gs, cell + c * cs, cs, h + c * hs,
                        hs);
    }
    for (; b < blocks; ++b) {
      LstmTile<W, 1, 1>(l, w, b, k_end, x + c * xs, xs, x32 + c * xs32, xs32,
                        gin == nullptr ? nullptr : gin + c * gs, gs, cell + c * cs, cs, h + c * hs,
                        hs);
    }
  }
}

// One step of an LSTM over `cols` sequences (see LstmTile); pairs as for Linear.
void LstmStep(const PackedLstm& l, int k_end, const float* x, std::ptrdiff_t xs, const float* gin,
              std::ptrdiff_t gs, float* cell, std::ptrdiff_t cs, float* h, std::ptrdiff_t hs,
              int cols, float* pairs) {
#if defined(TRAJPRED_KERNEL_BF16)
  const int rounded = k_end > l.fp32_in ? k_end - l.fp32_in : 0;
  RoundToPairs(x + l.fp32_in, xs, rounded, cols, pairs);
  LstmOver(l, l.weight_bf16, k_end, pairs, PairStride(rounded), x, xs, gin, gs, cell, cs, h, hs,
           cols);
#else
  (void)pairs;
  LstmOver(l, l.weight, k_end, x, xs, x, xs, gin, gs, cell, cs, h, hs, cols);
#endif
}

// Every scratch buffer starts on a cache line.
constexpr std::size_t kAlign = 64 / sizeof(float);
constexpr std::size_t Round(std::size_t floats) { return (floats + kAlign - 1) / kAlign * kAlign; }

// The scratch buffers of one call, carved in this order from one block.
struct Buffers {
  float* x[2];      // encoder columns [x_t, h_{t−1}], one per sequence, double-buffered
  float* cell;      // encoder cell state, one column per sequence
  float* grid;      // the nine encodings after LeakyReLU, per scene (slot order)
  float* patches;   // conv1's four 2×2 patches per scene
  float* conv1;     // conv1's output, per scene the 2×2 grid (conv2's single patch)
  float* hidden;    // conv2 or fc_i output, per scene
  float* z;         // decoder input [N, E] per scene
  float* gin;       // decoder input projection per scene
  float* dec_h[2];  // decoder hidden state, double-buffered
  float* dec_cell;  // decoder cell state
  float* point;     // out's padded output per scene
  float* history;   // the present slots' histories, gathered (scenes with empty slots)
  float* pairs;     // the bf16 kernel's rounded input columns of the product at hand
};

int Slots(const PackedNet& net) { return net.encodes_all_slots ? kSlots : 1; }

// SlotPresent of scene_layout.h, local to this set's namespace (see the file comment).
bool Present(SlotMask mask, int slot) { return ((mask >> slot) & 1u) != 0; }

// Floats of the largest RoundToPairs a call makes: the columns of each product but the
// embedding's (zero for the fp32 kernels).
std::size_t PairFloats(const PackedNet& net, int n) {
#if defined(TRAJPRED_KERNEL_BF16)
  const std::size_t seqs = static_cast<std::size_t>(Slots(net)) * n;
  std::size_t most = seqs * PairStride(net.enc.in);
  const auto product = [&](const PackedLinear& l, std::size_t cols) {
    const std::size_t floats = cols * PairStride(l.in);
    if (floats > most) most = floats;
  };
  if (net.has_cnn) {
    product(net.conv1, 4 * static_cast<std::size_t>(n));
    product(net.conv2, n);
  }
  if (net.has_fc_interaction) product(net.fc_i, n);
  if (net.has_cnn || net.has_fc_interaction) product(net.fc_n, n);
  if (net.has_ego_channel) product(net.fc_e, n);
  product(net.dec_input, n);
  product(net.out, n);
  const std::size_t decoder = n * PairStride(net.dec.hidden);
  return decoder > most ? decoder : most;
#else
  (void)net;
  (void)n;
  return 0;
#endif
}

// Floats of each buffer above, in order (the layout both Carve and ScratchFloats follow).
template <typename Visit>
void ForEachBuffer(const PackedNet& net, int n, Visit&& visit) {
  const std::size_t seqs = static_cast<std::size_t>(Slots(net)) * n;
  const std::size_t enc_col = net.enc.in;
  const std::size_t h_enc = net.enc.hidden;
  const std::size_t grid = net.has_cnn || net.has_fc_interaction ? kSlots * h_enc * n : 0;
  visit(seqs * enc_col);
  visit(seqs * enc_col);
  visit(seqs * h_enc);
  visit(grid);
  visit(net.has_cnn ? static_cast<std::size_t>(net.conv1.in) * 4 * n : 0);
  visit(net.has_cnn ? static_cast<std::size_t>(net.conv1.out_padded) * 4 * n : 0);
  visit(net.has_cnn              ? static_cast<std::size_t>(net.conv2.out_padded) * n
        : net.has_fc_interaction ? static_cast<std::size_t>(net.fc_i.out_padded) * n
                                 : 0);
  visit(static_cast<std::size_t>(net.decoder_input) * n);
  visit(static_cast<std::size_t>(net.dec_input.out_padded) * n);
  visit(static_cast<std::size_t>(net.dec.hidden) * n);
  visit(static_cast<std::size_t>(net.dec.hidden) * n);
  visit(static_cast<std::size_t>(net.dec.hidden) * n);
  visit(static_cast<std::size_t>(net.out.out_padded) * n);
  visit(net.encodes_all_slots ? seqs * kHistoryPoints * kCoords : 0);
  visit(PairFloats(net, n));
}

Buffers Carve(const PackedNet& net, int n, float* scratch) {
  Buffers b{};
  float** order[] = {&b.x[0],     &b.x[1],     &b.cell,  &b.grid,    &b.patches,
                     &b.conv1,    &b.hidden,   &b.z,     &b.gin,     &b.dec_h[0],
                     &b.dec_h[1], &b.dec_cell, &b.point, &b.history, &b.pairs};
  int next = 0;
  ForEachBuffer(net, n, [&](std::size_t floats) {
    *order[next++] = scratch;
    scratch += Round(floats);
  });
  return b;
}

// The histories the encoder reads: sequence q's point t is at history + q·stride + t·kCoords.
struct Sequences {
  const float* history;
  std::ptrdiff_t stride;
  int count;
  bool egos_first;  // sequence s is scene s's ego (else the scene layout: sequence s·9 + slot)
};

// Every slot of each scene as laid out in the scene, or the ego's slot alone (vanilla_lstm).
Sequences SceneSequences(const PackedNet& net, const float* scenes, int n) {
  if (net.encodes_all_slots) return {scenes, kHistoryPoints * kCoords, kSlots * n, false};
  return {scenes + SceneIndex(kEgoSlot, 0, 0), static_cast<std::ptrdiff_t>(kSceneFloats), n, true};
}

// The present slots only, copied into b.history: the n egos first, then the present
// neighbours of scene 0, scene 1, … in slot order. An empty slot's history is never read.
Sequences PresentSequences(const float* scenes, const SlotMask* masks, int n, const Buffers& b) {
  constexpr int kSequenceFloats = kHistoryPoints * kCoords;
  float* next = b.history;
  const auto copy = [&](const float* from) {
    for (int j = 0; j < kSequenceFloats; j += kL) Store(next + j, Load(from + j));
    next += kSequenceFloats;
  };
  for (int s = 0; s < n; ++s) copy(scenes + s * kSceneFloats + SceneIndex(kEgoSlot, 0, 0));
  for (int s = 0; s < n; ++s) {
    for (int slot = 0; slot < kSlots; ++slot) {
      if (slot != kEgoSlot && Present(masks[s], slot)) {
        copy(scenes + s * kSceneFloats + SceneIndex(slot, 0, 0));
      }
    }
  }
  return {b.history, kSequenceFloats, static_cast<int>((next - b.history) / kSequenceFloats), true};
}

// The encoder over the sequences; returns the buffer holding the last hidden states (at offset
// `in` of each column) after the cell states.
float* Encode(const PackedNet& net, const Sequences& sequences, const Buffers& b) {
  const int seqs = sequences.count;
  const int in = net.emb.out;  // the embedding is the first part of each column
  const std::ptrdiff_t col = net.enc.in;
  const float* history = sequences.history;
  const std::ptrdiff_t stride = sequences.stride;
  for (std::size_t i = 0; i < static_cast<std::size_t>(seqs) * net.enc.hidden; ++i) b.cell[i] = 0;
  float* cur = b.x[0];
  float* next = b.x[1];
  for (int t = 0; t < kHistoryPoints; ++t) {
    Linear(net.emb, history + t * kCoords, stride, cur, col, seqs, /*leaky=*/true, b.pairs);
    // The initial hidden state is zero: the first step reads the embedding alone.
    LstmStep(net.enc, t == 0 ? in : net.enc.in, cur, col, nullptr, 0, b.cell, net.enc.hidden,
             next + in, col, seqs, b.pairs);
    float* done = next;
    next = cur;
    cur = done;
  }
  return cur;
}

// The nine encodings of each scene after LeakyReLU, in slot order, an empty slot's zero
// (masks null: every slot present, the sequences in the scene layout; otherwise egos first).
void Interaction(const PackedNet& net, const float* enc, const SlotMask* masks, int n,
                 const Buffers& b) {
  const int in = net.emb.out;
  const int hid = net.enc.hidden;
  const std::ptrdiff_t col = net.enc.in;
  const std::ptrdiff_t grid_col = static_cast<std::ptrdiff_t>(kSlots) * hid;
  std::ptrdiff_t next_neighbour = n;
  for (int s = 0; s < n; ++s) {
    for (int slot = 0; slot < kSlots; ++slot) {
      float* g = b.grid + s * grid_col + slot * hid;
      if (masks != nullptr && !Present(masks[s], slot)) {
        for (int j = 0; j < hid; j += kL) Store(g + j, Set1(0.0f));
        continue;
      }
      const std::ptrdiff_t q = masks == nullptr   ? static_cast<std::ptrdiff_t>(s) * kSlots + slot
                               : slot == kEgoSlot ? s
                                                  : next_neighbour++;
      const float* h = enc + q * col + in;
      for (int j = 0; j < hid; j += kL) Store(g + j, LeakyRelu(Load(h + j)));
    }
  }
  const float* hidden = b.hidden;
  if (net.has_cnn) {
    // The 3×3 grid's four 2×2 patches, each its cells (r,c), (r,c+1), (r+1,c), (r+1,c+1).
    const std::ptrdiff_t patch = net.conv1.in;
    for (int s = 0; s < n; ++s) {
      for (int p = 0; p < 4; ++p) {
        const int r = p / 2;
        const int c = p % 2;
        const int cells[4] = {r * 3 + c, r * 3 + c + 1, (r + 1) * 3 + c, (r + 1) * 3 + c + 1};
        float* dst = b.patches + (static_cast<std::ptrdiff_t>(s) * 4 + p) * patch;
        for (int k = 0; k < 4; ++k) {
          const float* src = b.grid + s * grid_col + cells[k] * hid;
          for (int j = 0; j < hid; j += kL) Store(dst + k * hid + j, Load(src + j));
        }
      }
    }
    Linear(net.conv1, b.patches, patch, b.conv1, net.conv1.out_padded, 4 * n, true, b.pairs);
    // A 2×2 grid is its own patch: a scene's four cells are consecutive.
    Linear(net.conv2, b.conv1, 4 * net.conv1.out_padded, b.hidden, net.conv2.out_padded, n, true,
           b.pairs);
    Linear(net.fc_n, hidden, net.conv2.out_padded, b.z, net.decoder_input, n, true, b.pairs);
  } else {
    Linear(net.fc_i, b.grid, grid_col, b.hidden, net.fc_i.out_padded, n, true, b.pairs);
    Linear(net.fc_n, hidden, net.fc_i.out_padded, b.z, net.decoder_input, n, true, b.pairs);
  }
}

void Decode(const PackedNet& net, int n, float* futures, const Buffers& b) {
  const int hid = net.dec.hidden;
  const std::ptrdiff_t gs = net.dec_input.out_padded;
  Linear(net.dec_input, b.z, net.decoder_input, b.gin, gs, n, false, b.pairs);
  for (std::size_t i = 0; i < static_cast<std::size_t>(n) * hid; ++i) b.dec_cell[i] = 0;
  float* cur = b.dec_h[0];
  float* next = b.dec_h[1];
  for (int t = 0; t < kFuturePoints; ++t) {
    LstmStep(net.dec, t == 0 ? 0 : hid, cur, hid, b.gin, gs, b.dec_cell, hid, next, hid, n,
             b.pairs);
    Linear(net.out, next, hid, b.point, net.out.out_padded, n, false, b.pairs);
    for (int s = 0; s < n; ++s) {
      for (int k = 0; k < kCoords; ++k) {
        futures[s * kFutureFloats + FutureIndex(t, k)] = b.point[s * net.out.out_padded + k];
      }
    }
    float* done = next;
    next = cur;
    cur = done;
  }
}

}  // namespace

extern const int kLanes = kL;

std::size_t ScratchFloats(const PackedNet& net, int n) {
  std::size_t total = 0;
  ForEachBuffer(net, n, [&](std::size_t floats) { total += Round(floats); });
  return total;
}

void Forward(const PackedNet& net, const float* scenes, const SlotMask* masks, int n,
             float* futures, float* scratch) {
  const Buffers b = Carve(net, n, scratch);
  if (!net.encodes_all_slots) masks = nullptr;  // the ego alone is read, and it is never empty
  const Sequences sequences =
      masks == nullptr ? SceneSequences(net, scenes, n) : PresentSequences(scenes, masks, n, b);
  const float* enc = Encode(net, sequences, b);
  const int in = net.emb.out;
  const std::ptrdiff_t col = net.enc.in;
  if (net.has_cnn || net.has_fc_interaction) Interaction(net, enc, masks, n, b);
  if (net.has_ego_channel) {
    // fc_e reads the ego's raw last hidden state; E follows N in z.
    const int ego = sequences.egos_first ? 0 : kEgoSlot;
    const int stride = sequences.egos_first ? 1 : kSlots;
    const int row = net.has_cnn || net.has_fc_interaction ? net.fc_n.out : 0;
    Linear(net.fc_e, enc + ego * col + in, stride * col, b.z + row, net.decoder_input, n, true,
           b.pairs);
  }
  Decode(net, n, futures, b);
}

}  // namespace trajpred::kernels::TRAJPRED_KERNEL_NS
