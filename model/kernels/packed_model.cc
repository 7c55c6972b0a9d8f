#include "model/kernels/packed_model.h"

#include <algorithm>
#include <bit>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <utility>

#include "model/core/architecture.h"

namespace trajpred {
namespace {

// Scenes per kernel call: a chunk's activations (about 5 KB per scene) stay in L2, and the
// encoder's 24 KB of packed weights in L1 across the chunk's sequences.
constexpr int kChunkScenes = 32;

int RoundUp(int n, int multiple) { return (n + multiple - 1) / multiple * multiple; }

// Packed rows of a linear layer, row r of the packed matrix being row_of(r) of W (or zero past
// the layer's rows).
template <typename RowOf>
std::vector<float> PackRows(const MatrixT<float>& w, int padded_rows, int lanes, RowOf row_of) {
  const int in = static_cast<int>(w.cols());
  std::vector<float> packed(static_cast<size_t>(padded_rows) * in, 0.0f);
  for (int r = 0; r < padded_rows; ++r) {
    const int row = row_of(r);
    if (row >= w.rows()) continue;
    const int panel = r / lanes;
    const int lane = r % lanes;
    for (int k = 0; k < in; ++k) {
      packed[(static_cast<size_t>(panel) * in + k) * lanes + lane] = w(row, k);
    }
  }
  return packed;
}

// Packed row r of a gate-interleaved LSTM layout (packed_net.h) is this row of PyTorch's 4H.
int GateRow(int r, int hidden, int lanes) {
  const int block = r / (4 * lanes);
  const int gate = r / lanes % 4;
  return gate * hidden + block * lanes + r % lanes;
}

// The factor packed row r of an LSTM is scaled by: ½ for the σ gates (i, f, o), 1 for g.
float GateScale(int r, int lanes) { return r / lanes % 4 == 2 ? 1.0f : 0.5f; }

// Halves the σ gates' rows of a packed gate-interleaved linear layer (rows panel by panel).
void ScaleGateRows(std::vector<float>& packed, int in, int lanes) {
  for (size_t i = 0; i < packed.size(); ++i) {
    packed[i] *= GateScale(static_cast<int>(i / (static_cast<size_t>(in) * lanes) * lanes), lanes);
  }
}

// W (4H × in, PyTorch's gate order) in the gate-interleaved LSTM layout of packed_net.h, the σ
// gates halved.
std::vector<float> PackLstm(const MatrixT<float>& w, int hidden, int lanes) {
  const int in = static_cast<int>(w.cols());
  std::vector<float> packed(static_cast<size_t>(4) * hidden * in);
  for (int b = 0; b < hidden / lanes; ++b) {
    for (int k = 0; k < in; ++k) {
      for (int gate = 0; gate < 4; ++gate) {
        for (int l = 0; l < lanes; ++l) {
          packed[((static_cast<size_t>(b) * in + k) * 4 + gate) * lanes + l] =
              w(gate * hidden + b * lanes + l, k) * (gate == 2 ? 1.0f : 0.5f);
        }
      }
    }
  }
  return packed;
}

// The bf16 nearest to f (even on a tie), as its bits; a NaN stays a (quiet) NaN. This is what
// the kernel's VCVTNE2PS2BF16 gives its inputs (which also flushes denormals to zero), so
// weights and inputs round alike.
uint16_t RoundToBf16(float f) {
  const uint32_t bits = std::bit_cast<uint32_t>(f);
  if ((bits & 0x7fffffffu) > 0x7f800000u) return static_cast<uint16_t>((bits >> 16) | 0x40u);
  return static_cast<uint16_t>((bits + 0x7fffu + ((bits >> 16) & 1u)) >> 16);
}

// A packed fp32 layout (packed_net.h) whose element ((o·in + k)·group + g)·lanes + l is input k
// of lane l (group 1 for a linear layer's panels, 4 gates for an LSTM's blocks) in the bf16
// layout: inputs in pairs, each lane's pair side by side.
std::vector<uint16_t> PackBf16(const std::vector<float>& packed, int in, int group, int lanes) {
  const size_t per_outer = static_cast<size_t>(in) * group * lanes;
  const size_t outers = packed.size() / per_outer;
  const int pairs = (in + 1) / 2;
  std::vector<uint16_t> bf16(outers * pairs * group * lanes * 2, 0);
  for (size_t o = 0; o < outers; ++o) {
    for (int k = 0; k < in; ++k) {
      for (int g = 0; g < group; ++g) {
        for (int l = 0; l < lanes; ++l) {
          const float w = packed[((o * in + k) * group + g) * lanes + l];
          bf16[(((o * pairs + k / 2) * group + g) * lanes + l) * 2 + k % 2] = RoundToBf16(w);
        }
      }
    }
  }
  return bf16;
}

// A scratch block of the calling thread, on a cache line, grown on demand and then reused.
float* ThreadScratch(size_t floats) {
  constexpr size_t kAlign = 64 / sizeof(float);
  thread_local std::vector<float> scratch;
  if (scratch.size() < floats + kAlign) scratch.resize(floats + kAlign);
  const uintptr_t address = reinterpret_cast<uintptr_t>(scratch.data());
  return scratch.data() + (kAlign - address / sizeof(float) % kAlign) % kAlign;
}

}  // namespace

PackedModel::PackedModel(const ModelParams<float>& p, Isa isa, Precision precision)
    : isa_(precision == Precision::kBf16 ? Isa::kAvx512 : isa), precision_(precision) {
  int lanes = 0;
  switch (isa_) {
    case Isa::kBaseline:
      lanes = kernels::baseline::kLanes;
      scratch_floats_ = kernels::baseline::ScratchFloats;
      forward_ = kernels::baseline::Forward;
      break;
    case Isa::kAvx2:
      lanes = kernels::avx2::kLanes;
      scratch_floats_ = kernels::avx2::ScratchFloats;
      forward_ = kernels::avx2::Forward;
      break;
    case Isa::kAvx512:
      lanes = kernels::avx512::kLanes;
      scratch_floats_ = kernels::avx512::ScratchFloats;
      forward_ = kernels::avx512::Forward;
      break;
  }
  const bool bf16 = precision == Precision::kBf16;
  if (bf16) {
    lanes = kernels::avx512bf16::kLanes;
    scratch_floats_ = kernels::avx512bf16::ScratchFloats;
    forward_ = kernels::avx512bf16::Forward;
  }
  // The packed weights of a layer in this precision.
  const auto weights = [&](auto& layer, std::vector<float> packed, int group) {
    if (bf16) {
      layer.weight_bf16 = StoreBf16(PackBf16(packed, layer.in, group, lanes));
    } else {
      layer.weight = Store(std::move(packed));
    }
  };
  const ArchitectureTraits traits = TraitsOf(p.arch);
  net_.lanes = lanes;
  net_.encodes_all_slots = traits.encodes_all_slots;
  net_.has_ego_channel = traits.has_ego_channel;
  net_.has_cnn = traits.has_cnn;
  net_.has_fc_interaction = traits.has_fc_interaction;
  net_.decoder_input = traits.decoder_input;

  // Every layer but `out` has a multiple of the lanes as rows (so that a layer's output can be
  // written in place inside a wider column, as fc_n and fc_e share z); `out` is padded.
  // `fp32`: the layer stays fp32 in bf16 too (forward_kernel.inc says why).
  const auto linear = [&](const LinearParams<float>& l, bool may_pad, bool fp32 = false) {
    kernels::PackedLinear packed;
    packed.in = l.in();
    packed.out = l.out();
    packed.out_padded = RoundUp(l.out(), lanes);
    if (!may_pad && packed.out_padded != packed.out) {
      std::fprintf(stderr, "trajpred: a layer of %d rows does not fill %d-float vectors\n", l.out(),
                   lanes);
      std::abort();  // the layer table's sizes changed: a bug, not an input
    }
    std::vector<float> w = PackRows(l.weight, packed.out_padded, lanes, [](int r) { return r; });
    if (fp32) {
      packed.weight = Store(std::move(w));
    } else {
      weights(packed, std::move(w), 1);
    }
    std::vector<float> bias(packed.out_padded, 0.0f);
    std::copy_n(l.bias.data(), l.out(), bias.begin());
    packed.bias = Store(std::move(bias));
    return packed;
  };
  net_.emb = linear(p.emb, false, /*fp32=*/true);
  if (traits.has_ego_channel) net_.fc_e = linear(p.fc_e, false);
  if (traits.has_cnn) {
    net_.conv1 = linear(p.conv1, false);
    net_.conv2 = linear(p.conv2, false);
  }
  if (traits.has_fc_interaction) net_.fc_i = linear(p.fc_i, false);
  if (traits.has_cnn || traits.has_fc_interaction) net_.fc_n = linear(p.fc_n, false);
  net_.out = linear(p.out, true, /*fp32=*/true);

  // The encoder: [W_ih | W_hh] in one gate-interleaved matrix, both biases summed; in bf16,
  // W_ih stays fp32 (forward_kernel.inc says why) and W_hh alone is bf16.
  {
    const int hidden = p.enc.hidden();
    const int rows = 4 * hidden;
    MatrixT<float> w(rows, p.enc.in() + hidden);
    w << p.enc.w_ih, p.enc.w_hh;
    const auto row_of = [&](int r) { return GateRow(r, hidden, lanes); };
    net_.enc.in = static_cast<int>(w.cols());
    net_.enc.hidden = hidden;
    if (bf16) {
      net_.enc.fp32_in = p.enc.in();
      net_.enc.weight = Store(PackLstm(p.enc.w_ih, hidden, lanes));
      net_.enc.weight_bf16 =
          StoreBf16(PackBf16(PackLstm(p.enc.w_hh, hidden, lanes), hidden, 4, lanes));
    } else {
      net_.enc.weight = Store(PackLstm(w, hidden, lanes));
    }
    std::vector<float> bias(rows);
    for (int r = 0; r < rows; ++r) {
      bias[r] = (p.enc.b_ih(row_of(r)) + p.enc.b_hh(row_of(r))) * GateScale(r, lanes);
    }
    net_.enc.bias = Store(std::move(bias));
  }
  // The decoder: the constant input projection as a linear layer with gate-interleaved rows
  // and both biases, and W_hh alone for the steps.
  {
    const int hidden = p.dec.hidden();
    const int rows = 4 * hidden;
    const auto row_of = [&](int r) { return GateRow(r, hidden, lanes); };
    net_.dec_input.in = p.dec.in();
    net_.dec_input.out = rows;
    net_.dec_input.out_padded = rows;
    std::vector<float> weight = PackRows(p.dec.w_ih, rows, lanes, row_of);
    ScaleGateRows(weight, p.dec.in(), lanes);
    weights(net_.dec_input, std::move(weight), 1);
    std::vector<float> bias(rows);
    for (int r = 0; r < rows; ++r) {
      bias[r] = (p.dec.b_ih(row_of(r)) + p.dec.b_hh(row_of(r))) * GateScale(r, lanes);
    }
    net_.dec_input.bias = Store(std::move(bias));
    net_.dec.in = hidden;
    net_.dec.hidden = hidden;
    weights(net_.dec, PackLstm(p.dec.w_hh, hidden, lanes), 4);
  }
}

float* PackedModel::Store(std::vector<float> packed) {
  storage_.push_back(std::move(packed));
  return storage_.back().data();
}

uint16_t* PackedModel::StoreBf16(std::vector<uint16_t> packed) {
  storage_bf16_.push_back(std::move(packed));
  return storage_bf16_.back().data();
}

void PackedModel::Forward(const float* scenes, const SlotMask* masks, int n, float* futures) const {
  float* scratch = ThreadScratch(scratch_floats_(net_, std::min(n, kChunkScenes)));
  for (int start = 0; start < n; start += kChunkScenes) {
    const int count = std::min(kChunkScenes, n - start);
    forward_(net_, scenes + static_cast<size_t>(start) * kSceneFloats,
             masks == nullptr ? nullptr : masks + start, count,
             futures + static_cast<size_t>(start) * kFutureFloats, scratch);
  }
}

}  // namespace trajpred
