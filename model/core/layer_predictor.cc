// The four neural architectures of docs/MODEL.md as one forward pass of the layer code (the
// Eigen layers training differentiates), with the optional parts switched by
// ArchitectureTraits, over chunks of scenes, in per-thread scratch space. The served forward
// pass is the packed one (neural_predictor.cc); this is the reference it is tested against
// and the anchor it is measured against.
#include <algorithm>
#include <bit>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "model/core/predictor.h"
#include "model/layers/conv2x2.h"
#include "model/layers/leaky_relu.h"
#include "model/layers/linear.h"
#include "model/layers/lstm.h"

namespace trajpred {
namespace {

// Scenes per forward chunk: large enough for matrix–matrix products, small enough that a
// chunk's activations stay in cache (see docs/BENCHMARKS.md for the measurement).
constexpr int kChunkScenes = 64;

// Up to this many scenes, the encoder's input projection is one product over all steps.
constexpr int kWholeHistoryScenes = 1;

// Every scratch view starts on a cache line. Measured: with views at arbitrary 16-byte offsets,
// which depend on the allocator's state, the same batch ran up to 1.7 times slower.
constexpr size_t kAlignFloats = 64 / sizeof(float);
// More than the Take calls of one chunk (plus one for the start), so that rounding up fits.
constexpr size_t kMaxTakes = 18;

// Scratch space of the calling thread, grown on demand and then reused by every call.
float* ThreadScratch(size_t floats) {
  thread_local std::vector<float> scratch;
  if (scratch.size() < floats) scratch.resize(floats);
  return scratch.data();
}

// Hands out consecutive views of one scratch block, each on a cache line.
class ScratchCursor {
 public:
  explicit ScratchCursor(size_t floats)
      : next_(ThreadScratch(floats + kMaxTakes * kAlignFloats)),
        left_(floats + kMaxTakes * kAlignFloats) {
    const size_t skip =
        (kAlignFloats - reinterpret_cast<uintptr_t>(next_) / sizeof(float) % kAlignFloats) %
        kAlignFloats;
    next_ += skip;
    left_ -= skip;
  }
  StridedMap<float> Take(int rows, int cols) {
    const size_t size =
        (static_cast<size_t>(rows) * cols + kAlignFloats - 1) / kAlignFloats * kAlignFloats;
    if (size > left_) {  // ScratchFloatsFor disagrees with the Take calls: a bug, not an input.
      std::fprintf(stderr, "trajpred: scratch space exhausted\n");
      std::abort();
    }
    float* data = next_;
    next_ += size;
    left_ -= size;
    return StridedMap<float>(data, rows, cols, Eigen::OuterStride<>(rows));
  }

 private:
  float* next_;
  size_t left_;
};

class LayerPredictor final : public Predictor {
 public:
  explicit LayerPredictor(ModelParams<float> params)
      : p_(std::move(params)), traits_(TraitsOf(p_.arch)) {}

  Architecture architecture() const override { return p_.arch; }

 protected:
  void PredictBatch(const float* scenes, const SlotMask* masks, int n,
                    float* futures) const override {
    for (int start = 0; start < n; start += kChunkScenes) {
      const int count = std::min(kChunkScenes, n - start);
      PredictChunk(scenes + static_cast<size_t>(start) * kSceneFloats,
                   masks == nullptr ? nullptr : masks + start, count,
                   futures + static_cast<size_t>(start) * kFutureFloats);
    }
    if (p_.base == OutputBase::kConstantVelocity) ShiftByConstantVelocity(scenes, n, 1, futures);
  }

 private:
  // Floats of scratch space a chunk of n scenes with `seqs` encoder sequences needs, the
  // sequences gathered from the scenes or not, and the encodings scattered into a grid with
  // empty cells or not; mirrors the Take calls below.
  size_t ScratchFloatsFor(int n, size_t seqs, bool gathered, bool scattered) const {
    size_t total = (gathered ? kCoords * kHistoryPoints * seqs : 0) +
                   (kEmbedding + (4 + 2) * kEncoderHidden) * seqs;
    if (n <= kWholeHistoryScenes)
      total += (kEmbedding + 4 * kEncoderHidden) * kHistoryPoints * seqs;
    if (scattered) total += static_cast<size_t>(kEncoderHidden) * kSlots * n;
    if (traits_.has_cnn) {
      total += static_cast<size_t>(4 * kEncoderHidden) * 4 * n +
               static_cast<size_t>(kConv1Channels) * 4 * n + kConv2Channels * n;
    }
    if (traits_.has_fc_interaction) total += static_cast<size_t>(p_.fc_i.out()) * n;
    total += static_cast<size_t>(traits_.decoder_input) * n +
             static_cast<size_t>(4 * kDecoderHidden) * n * 2 + 2 * kDecoderHidden * n;
    return total;
  }

  // A chunk's scenes are encoded as one of three sets of sequences:
  //   complete   all nine slots of every scene, in the scene layout: sequence s·9 + slot;
  //   ego only   the ego of every scene (vanilla_lstm): sequence s;
  //   masked     the present slots only, gathered egos first: sequence s is scene s's ego,
  //              then the present neighbours of scene 0, scene 1, … in slot order.
  // In the last two the ego of scene s is sequence s.
  void PredictChunk(const float* scenes, const SlotMask* masks, int n, float* futures) const {
    if (!traits_.encodes_all_slots ||
        (masks != nullptr &&
         std::all_of(masks, masks + n, [](SlotMask m) { return m == kAllSlots; }))) {
      masks = nullptr;
    }
    const bool ego_only = !traits_.encodes_all_slots;
    const bool masked = masks != nullptr;
    const bool interaction = traits_.has_cnn || traits_.has_fc_interaction;
    int seqs = ego_only ? n : kSlots * n;
    if (masked) {
      seqs = 0;
      for (int s = 0; s < n; ++s) seqs += std::popcount(masks[s]);
    }
    const int steps = seqs * kHistoryPoints;
    ScratchCursor scratch(ScratchFloatsFor(n, seqs, ego_only || masked, masked && interaction));

    // Encoder input: one column per (sequence, time step), sequence-major. With all nine slots
    // that is exactly the scene layout; otherwise the sequences are gathered.
    const float* history = scenes;
    if (ego_only || masked) {
      StridedMap<float> gathered = scratch.Take(kCoords, steps);
      constexpr int kSequenceFloats = kHistoryPoints * kCoords;
      float* next = gathered.data();
      for (int s = 0; s < n; ++s, next += kSequenceFloats) {
        std::copy_n(scenes + s * kSceneFloats + SceneIndex(kEgoSlot, 0, 0), kSequenceFloats, next);
      }
      for (int s = 0; masked && s < n; ++s) {
        for (int slot = 0; slot < kSlots; ++slot) {
          if (slot == kEgoSlot || !SlotPresent(masks[s], slot)) continue;
          std::copy_n(scenes + s * kSceneFloats + SceneIndex(slot, 0, 0), kSequenceFloats, next);
          next += kSequenceFloats;
        }
      }
      history = gathered.data();
    }

    // The encoder's input projection (emb, LeakyReLU, W_ih): for a few scenes, one product over
    // all 16 steps (the weights are packed once, not 16 times); for more, one step at a time
    // just before the recurrent step, so that a step's activations stay in L1/L2. (Measured:
    // projecting all steps at once takes 4.7 MB for 64 scenes, beyond L2, and ran at half the
    // throughput; with chunks small enough for L2 the recurrent products were too narrow.)
    const bool whole_history = n <= kWholeHistoryScenes;
    StridedMap<float> projected = scratch.Take(4 * kEncoderHidden, whole_history ? steps : 0);
    if (whole_history) {
      ConstStridedMap<float> x(history, kCoords, steps, Eigen::OuterStride<>(kCoords));
      StridedMap<float> embedded = scratch.Take(kEmbedding, steps);
      LinearForward<float>(p_.emb, x, embedded);
      LeakyReluInPlace<float>(embedded, kLeakySlope);
      LstmInputProjection<float>(p_.enc, embedded, projected);
    }
    StridedMap<float> embedded = scratch.Take(kEmbedding, whole_history ? 0 : seqs);
    StridedMap<float> gates = scratch.Take(4 * kEncoderHidden, seqs);
    StridedMap<float> c = scratch.Take(kEncoderHidden, seqs);
    StridedMap<float> h = scratch.Take(kEncoderHidden, seqs);
    for (int t = 0; t < kHistoryPoints; ++t) {
      if (whole_history) {
        ConstStridedMap<float> step_in(projected.data() + t * 4 * kEncoderHidden,
                                       4 * kEncoderHidden, seqs,
                                       Eigen::OuterStride<>(4 * kEncoderHidden * kHistoryPoints));
        LstmStep<float>(p_.enc, step_in, h, c, t == 0, gates, c, h);
        continue;
      }
      ConstStridedMap<float> x(history + t * kCoords, kCoords, seqs,
                               Eigen::OuterStride<>(kHistoryPoints * kCoords));
      LinearForward<float>(p_.emb, x, embedded);
      LeakyReluInPlace<float>(embedded, kLeakySlope);
      LstmInputProjection<float>(p_.enc, embedded, gates);
      LstmStep<float>(p_.enc, gates, h, c, t == 0, gates, c, h);
    }

    // Decoder input z = [N; E] (interaction features first), written in place by the layers.
    const int z_rows = traits_.decoder_input;
    StridedMap<float> z = scratch.Take(z_rows, n);
    const int ego_row = interaction ? kInteractionFeatures : 0;
    if (traits_.has_ego_channel) {
      const bool complete = !ego_only && !masked;
      ConstStridedMap<float> ego_h(h.data() + (complete ? kEgoSlot * kEncoderHidden : 0),
                                   kEncoderHidden, n,
                                   Eigen::OuterStride<>((complete ? kSlots : 1) * kEncoderHidden));
      auto ego_features = z.middleRows(ego_row, kEgoFeatures);
      LinearForward<float>(p_.fc_e, ego_h, ego_features);
      LeakyReluInPlace<float>(ego_features, kLeakySlope);
    }
    if (interaction) {
      // The nine encodings of each scene in slot order, an empty slot's being zero.
      StridedMap<float> encodings = masked ? scratch.Take(kEncoderHidden, kSlots * n) : h;
      if (masked) {
        encodings.setZero();
        int next = n;
        for (int s = 0; s < n; ++s) {
          for (int slot = 0; slot < kSlots; ++slot) {
            if (!SlotPresent(masks[s], slot)) continue;
            encodings.col(s * kSlots + slot) = h.col(slot == kEgoSlot ? s : next++);
          }
        }
      }
      // LeakyReLU(0) = 0: an empty slot's encoding stays zero.
      LeakyReluInPlace<float>(encodings, kLeakySlope);
      StridedMap<float> hidden =
          traits_.has_cnn ? Grid(encodings, n, scratch) : Dense(encodings, n, scratch);
      auto features = z.topRows(kInteractionFeatures);
      LinearForward<float>(p_.fc_n, hidden, features);
      LeakyReluInPlace<float>(features, kLeakySlope);
    }

    // The decoder sees the same z at every step, so its input projection is computed once.
    StridedMap<float> dec_in = scratch.Take(4 * kDecoderHidden, n);
    LstmInputProjection<float>(p_.dec, z, dec_in);
    StridedMap<float> dec_gates = scratch.Take(4 * kDecoderHidden, n);
    StridedMap<float> dec_c = scratch.Take(kDecoderHidden, n);
    StridedMap<float> dec_h = scratch.Take(kDecoderHidden, n);
    for (int t = 0; t < kFuturePoints; ++t) {
      LstmStep<float>(p_.dec, dec_in, dec_h, dec_c, t == 0, dec_gates, dec_c, dec_h);
      StridedMap<float> point(futures + FutureIndex(t, 0), kCoords, n,
                              Eigen::OuterStride<>(kFutureFloats));
      LinearForward<float>(p_.out, dec_h, point);
    }
  }

  // conv1 + LeakyReLU, conv2 + LeakyReLU over the 3×3 grid of encodings → 128 × n.
  StridedMap<float> Grid(const StridedMap<float>& h, int n, ScratchCursor& scratch) const {
    StridedMap<float> patches = scratch.Take(4 * kEncoderHidden, 4 * n);
    Conv2x2Im2Col<float>(h, 3, 3, patches);
    StridedMap<float> conv1 = scratch.Take(kConv1Channels, 4 * n);
    LinearForward<float>(p_.conv1, patches, conv1);
    LeakyReluInPlace<float>(conv1, kLeakySlope);
    // A 2×2 grid is its own patch: the four cells of a scene are 4·64 consecutive values.
    ConstStridedMap<float> conv2_in(conv1.data(), 4 * kConv1Channels, n,
                                    Eigen::OuterStride<>(4 * kConv1Channels));
    StridedMap<float> conv2 = scratch.Take(kConv2Channels, n);
    LinearForward<float>(p_.conv2, conv2_in, conv2);
    LeakyReluInPlace<float>(conv2, kLeakySlope);
    return conv2;
  }

  // fc_i + LeakyReLU over the nine encodings flattened in slot order → 128 × n.
  StridedMap<float> Dense(const StridedMap<float>& h, int n, ScratchCursor& scratch) const {
    ConstStridedMap<float> flat(h.data(), kSlots * kEncoderHidden, n,
                                Eigen::OuterStride<>(kSlots * kEncoderHidden));
    StridedMap<float> fc = scratch.Take(p_.fc_i.out(), n);
    LinearForward<float>(p_.fc_i, flat, fc);
    LeakyReluInPlace<float>(fc, kLeakySlope);
    return fc;
  }

  ModelParams<float> p_;
  ArchitectureTraits traits_;
};

}  // namespace

std::unique_ptr<Predictor> MakeLayerPredictor(ModelParams<float> params) {
  if (!TraitsOf(params.arch).has_weights) return MakeConstantVelocityPredictor();
  return std::make_unique<LayerPredictor>(std::move(params));
}

}  // namespace trajpred
