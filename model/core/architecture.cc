#include "model/core/architecture.h"

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "model/core/layer_table.h"

namespace trajpred {

const std::vector<Architecture>& AllArchitectures() {
  static const std::vector<Architecture> kAll = {
      Architecture::kVanillaLstm, Architecture::kFcLstm, Architecture::kInteractionOnly,
      Architecture::kCnnLstm, Architecture::kConstantVelocity};
  return kAll;
}

absl::string_view ArchitectureName(Architecture arch) {
  switch (arch) {
    case Architecture::kCnnLstm:
      return "cnn_lstm";
    case Architecture::kFcLstm:
      return "fc_lstm";
    case Architecture::kInteractionOnly:
      return "interaction_only";
    case Architecture::kVanillaLstm:
      return "vanilla_lstm";
    case Architecture::kConstantVelocity:
      return "constant_velocity";
  }
  return "unknown";
}

absl::StatusOr<Architecture> ParseArchitecture(absl::string_view name) {
  for (Architecture arch : AllArchitectures()) {
    if (ArchitectureName(arch) == name) return arch;
  }
  return absl::InvalidArgumentError(absl::StrCat(
      "unknown architecture '", name,
      "' (expected cnn_lstm, fc_lstm, interaction_only, vanilla_lstm or constant_velocity)"));
}

ArchitectureTraits TraitsOf(Architecture arch) {
  switch (arch) {
    case Architecture::kCnnLstm:
      return {true, true, true, true, false, kInteractionFeatures + kEgoFeatures};
    case Architecture::kFcLstm:
      return {true, true, true, false, true, kInteractionFeatures + kEgoFeatures};
    case Architecture::kInteractionOnly:
      return {true, true, false, true, false, kInteractionFeatures};
    case Architecture::kVanillaLstm:
      return {true, false, true, false, false, kEgoFeatures};
    case Architecture::kConstantVelocity:
      return {false, false, false, false, false, 0};
  }
  return {};
}

std::vector<TensorSpec> ExpectedTensors(Architecture arch) {
  std::vector<TensorSpec> specs;
  ForEachLayer(arch, [&](const LayerSpec& layer) {
    ForEachTensor(layer, [&](absl::string_view suffix, absl::Span<const int64_t> shape) {
      specs.push_back({TensorName(layer, suffix), {shape.begin(), shape.end()}});
    });
  });
  return specs;
}

}  // namespace trajpred
