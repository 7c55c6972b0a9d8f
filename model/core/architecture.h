// The five predictors of docs/MODEL.md and the tensors each one's weights file must hold.
#ifndef TRAJPRED_MODEL_CORE_ARCHITECTURE_H_
#define TRAJPRED_MODEL_CORE_ARCHITECTURE_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "model/core/scene_layout.h"

namespace trajpred {

enum class Architecture {
  kCnnLstm,
  kFcLstm,
  kInteractionOnly,
  kVanillaLstm,
  kConstantVelocity,
};

// All architectures, in the paper's table order with the baseline last.
const std::vector<Architecture>& AllArchitectures();

// "cnn_lstm", "fc_lstm", "interaction_only", "vanilla_lstm", "constant_velocity".
absl::string_view ArchitectureName(Architecture arch);

// The inverse of ArchitectureName; InvalidArgument listing the valid names otherwise.
absl::StatusOr<Architecture> ParseArchitecture(absl::string_view name);

// Which parts of the network (docs/MODEL.md) an architecture has; the layer table
// (layer_table.h) turns them into layers.
struct ArchitectureTraits {
  bool has_weights;         // false only for constant_velocity.
  bool encodes_all_slots;   // false: only the ego's history is encoded (vanilla_lstm).
  bool has_ego_channel;     // fc_e and E feed the decoder.
  bool has_cnn;             // conv1, conv2 (cnn_lstm, interaction_only).
  bool has_fc_interaction;  // fc_i (fc_lstm).
  int decoder_input;        // 96, 64 or 32.
};
ArchitectureTraits TraitsOf(Architecture arch);

// One tensor a weights file must hold: PyTorch name and shape.
struct TensorSpec {
  std::string name;
  std::vector<int64_t> shape;
};

// The exact tensor set of an architecture's state_dict(), in the order of the layer table
// (layer_table.h).
std::vector<TensorSpec> ExpectedTensors(Architecture arch);

// Layer sizes (docs/MODEL.md).
inline constexpr int kEmbedding = 16;
inline constexpr int kEncoderHidden = 32;
inline constexpr int kEgoFeatures = 32;
inline constexpr int kConv1Channels = 64;
inline constexpr int kConv2Channels = 128;
inline constexpr int kFcInteractionFeatures = 128;  // fc_i's output, in conv2's place
static_assert(kFcInteractionFeatures == kConv2Channels, "fc_n reads either conv2 or fc_i");
inline constexpr int kInteractionFeatures = 64;
inline constexpr int kDecoderHidden = 64;
inline constexpr float kLeakySlope = 0.1f;

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_CORE_ARCHITECTURE_H_
