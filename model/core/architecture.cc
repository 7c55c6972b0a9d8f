#include "model/core/architecture.h"

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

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

namespace {

void AddLinear(std::vector<TensorSpec>& specs, const std::string& name, int in, int out) {
  specs.push_back({name + ".weight", {out, in}});
  specs.push_back({name + ".bias", {out}});
}

void AddLstm(std::vector<TensorSpec>& specs, const std::string& name, int in, int hidden) {
  specs.push_back({name + ".weight_ih_l0", {4 * hidden, in}});
  specs.push_back({name + ".weight_hh_l0", {4 * hidden, hidden}});
  specs.push_back({name + ".bias_ih_l0", {4 * hidden}});
  specs.push_back({name + ".bias_hh_l0", {4 * hidden}});
}

void AddConv(std::vector<TensorSpec>& specs, const std::string& name, int in, int out) {
  specs.push_back({name + ".weight", {out, in, 2, 2}});
  specs.push_back({name + ".bias", {out}});
}

}  // namespace

std::vector<TensorSpec> ExpectedTensors(Architecture arch) {
  const ArchitectureTraits traits = TraitsOf(arch);
  std::vector<TensorSpec> specs;
  if (!traits.has_weights) return specs;
  AddLinear(specs, "emb", kCoords, kEmbedding);
  AddLstm(specs, "enc", kEmbedding, kEncoderHidden);
  if (traits.has_ego_channel) AddLinear(specs, "fc_e", kEncoderHidden, kEgoFeatures);
  if (traits.has_cnn) {
    AddConv(specs, "conv1", kEncoderHidden, kConv1Channels);
    AddConv(specs, "conv2", kConv1Channels, kConv2Channels);
    AddLinear(specs, "fc_n", kConv2Channels, kInteractionFeatures);
  }
  if (traits.has_fc_interaction) {
    AddLinear(specs, "fc_i", kSlots * kEncoderHidden, 128);
    AddLinear(specs, "fc_n", 128, kInteractionFeatures);
  }
  AddLstm(specs, "dec", traits.decoder_input, kDecoderHidden);
  AddLinear(specs, "out", kDecoderHidden, kCoords);
  return specs;
}

}  // namespace trajpred
