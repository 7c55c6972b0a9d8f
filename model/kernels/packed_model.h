// A neural architecture's weights packed once, at load, into the layout the forward kernels of
// one instruction set read (packed_net.h), and the forward pass over them: no re-packing and,
// after a thread's first call, no allocation per call. Immutable once built and safe to call
// from many threads at once (each calling thread has its own scratch space).
#ifndef TRAJPRED_MODEL_KERNELS_PACKED_MODEL_H_
#define TRAJPRED_MODEL_KERNELS_PACKED_MODEL_H_

#include <cstddef>
#include <cstdint>
#include <vector>

#include "model/core/model_params.h"
#include "model/kernels/isa.h"
#include "model/kernels/packed_net.h"

namespace trajpred {

class PackedModel {
 public:
  // `params` must be of a neural architecture (not constant_velocity), with the shapes of the
  // layer table (as ParamsFromTensors and InitParams give), and `isa` supported by this CPU.
  // Precision::kBf16 (which must be PrecisionSupported) takes the bf16 kernel whatever `isa`
  // says, and holds the weights of every layer but the embedding in bf16 alone.
  PackedModel(const ModelParams<float>& params, Isa isa, Precision precision = Precision::kFp32);

  PackedModel(const PackedModel&) = delete;
  PackedModel& operator=(const PackedModel&) = delete;

  Isa isa() const { return isa_; }  // kAvx512 for Precision::kBf16
  Precision precision() const { return precision_; }

  // n ≥ 1 scenes (scene_layout.h) → n futures; masks is null (every slot present) or holds
  // n masks that passed CheckSlotMasks (predictor.h).
  void Forward(const float* scenes, const SlotMask* masks, int n, float* futures) const;

 private:
  using ScratchFn = std::size_t (*)(const kernels::PackedNet&, int);
  using ForwardFn = void (*)(const kernels::PackedNet&, const float*, const SlotMask*, int, float*,
                             float*);

  // Packed copies of the weights, which net_ points into.
  float* Store(std::vector<float> packed);
  std::uint16_t* StoreBf16(std::vector<std::uint16_t> packed);

  Isa isa_;
  Precision precision_;
  ScratchFn scratch_floats_;
  ForwardFn forward_;
  std::vector<std::vector<float>> storage_;
  std::vector<std::vector<std::uint16_t>> storage_bf16_;
  kernels::PackedNet net_;
};

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_KERNELS_PACKED_MODEL_H_
