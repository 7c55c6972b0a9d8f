#include "model/weights/model_file.h"

#include <cmath>
#include <utility>

#include "absl/strings/str_cat.h"
#include "model/weights/safetensors.h"
#include "model/weights/sha256.h"
#include "util/file_io.h"

namespace trajpred {

std::vector<float> CanaryScene() {
  std::vector<float> scene(kSceneFloats);
  for (int slot = 0; slot < kSlots; ++slot) {
    const float lane_x = 12.0f * static_cast<float>(slot / 3 - 1);
    const float gap_y = 60.0f * static_cast<float>(slot % 3 - 1);
    const float speed = 55.0f + 2.0f * static_cast<float>(slot);  // ft/s
    for (int t = 0; t < kHistoryPoints; ++t) {
      const float ago = static_cast<float>((kHistoryPoints - 1 - t) * kHistoryStepSeconds);
      scene[SceneIndex(slot, t, 0)] = lane_x + 0.1f * ago;
      scene[SceneIndex(slot, t, 1)] = gap_y - speed * ago;
    }
  }
  return scene;
}

bool TrainedWithEmptySlots(const std::map<std::string, std::string>& metadata) {
  auto it = metadata.find(kEmptySlotsKey);
  return it != metadata.end() && it->second == kEmptySlotsTrained;
}

SlotUse SlotUseOf(Architecture architecture, const std::map<std::string, std::string>& metadata) {
  if (!TraitsOf(architecture).encodes_all_slots) return SlotUse::kEgoOnly;
  return TrainedWithEmptySlots(metadata) ? SlotUse::kEmptySlots : SlotUse::kCompleteScenes;
}

namespace {

// `params_out`, when not null, receives a copy of the parameters.
absl::StatusOr<LoadedModel> LoadParsed(SafetensorsContents contents, std::string version,
                                       Precision precision,
                                       ModelParams<float>* params_out = nullptr) {
  size_t metadata_bytes = 0;
  for (const auto& [key, value] : contents.metadata) metadata_bytes += key.size() + value.size();
  if (metadata_bytes > kMaxModelMetadataBytes) {
    return absl::InvalidArgumentError(absl::StrCat(
        "model file: __metadata__ holds ", metadata_bytes, " bytes, more than the limit of ",
        kMaxModelMetadataBytes, " (a served model's info must fit in a reply)"));
  }
  auto arch_it = contents.metadata.find("architecture");
  if (arch_it == contents.metadata.end()) {
    return absl::InvalidArgumentError(
        "model file: __metadata__ has no 'architecture' (cnn_lstm, fc_lstm, interaction_only, "
        "vanilla_lstm or constant_velocity)");
  }
  absl::StatusOr<Architecture> arch = ParseArchitecture(arch_it->second);
  if (!arch.ok())
    return absl::InvalidArgumentError(absl::StrCat("model file: ", arch.status().message()));
  auto units = contents.metadata.find("units");
  if (units != contents.metadata.end() && units->second != "ft") {
    return absl::InvalidArgumentError(
        absl::StrCat("model file: units are '", units->second, "', the model works in 'ft'"));
  }
  auto empty_slots = contents.metadata.find(kEmptySlotsKey);
  if (empty_slots != contents.metadata.end() && empty_slots->second != kEmptySlotsTrained) {
    return absl::InvalidArgumentError(absl::StrCat("model file: ", kEmptySlotsKey, " is '",
                                                   empty_slots->second, "', expected '",
                                                   kEmptySlotsTrained, "' or no entry"));
  }
  absl::StatusOr<std::optional<TrainedRange>> range = TrainedRangeOf(contents.metadata);
  if (!range.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("model file: ", range.status().message()));
  }
  OutputBase base = OutputBase::kOrigin;
  if (auto it = contents.metadata.find(kOutputBaseKey); it != contents.metadata.end()) {
    absl::StatusOr<OutputBase> parsed = ParseOutputBase(it->second);
    if (!parsed.ok()) {
      return absl::InvalidArgumentError(
          absl::StrCat("model file: ", kOutputBaseKey, ": ", parsed.status().message()));
    }
    base = *parsed;
  }
  absl::StatusOr<ModelParams<float>> params = ParamsFromTensors(*arch, contents.tensors);
  if (!params.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("model file: ", params.status().message()));
  }
  params->base = base;
  contents.tensors.clear();  // the parameters hold their own copy
  if (params_out != nullptr) *params_out = *params;
  absl::StatusOr<std::unique_ptr<Predictor>> made = MakePredictorIn(*std::move(params), precision);
  if (!made.ok()) return made.status();
  std::shared_ptr<const Predictor> predictor = *std::move(made);

  // Finite weights can still overflow; a model must answer a normal scene with finite numbers.
  const std::vector<float> canary = CanaryScene();
  std::vector<float> future(kFutureFloats);
  if (absl::Status s = predictor->Predict(canary, absl::MakeSpan(future)); !s.ok()) return s;
  for (float v : future) {
    if (!std::isfinite(v)) {
      return absl::InvalidArgumentError(
          "model file: the canary scene's prediction is not finite (weights overflow)");
    }
  }
  // constant_velocity has no weights: whatever was asked, nothing runs in bf16.
  return LoadedModel{*arch,
                     std::move(predictor),
                     std::move(contents.metadata),
                     std::move(version),
                     TraitsOf(*arch).has_weights ? precision : Precision::kFp32,
                     *std::move(range)};
}

}  // namespace

absl::StatusOr<LoadedModel> LoadModelFromBytes(absl::string_view bytes, Precision precision) {
  absl::StatusOr<SafetensorsContents> contents = ParseSafetensors(bytes);
  if (!contents.ok()) return contents.status();
  return LoadParsed(*std::move(contents), Sha256Hex(bytes), precision);
}

absl::StatusOr<LoadedModel> LoadModelFromBytes(std::string&& bytes, Precision precision) {
  absl::StatusOr<SafetensorsContents> contents = ParseSafetensors(bytes);
  if (!contents.ok()) return contents.status();
  std::string version = Sha256Hex(bytes);
  std::string().swap(bytes);
  return LoadParsed(*std::move(contents), std::move(version), precision);
}

absl::StatusOr<LoadedModel> LoadModelFile(const std::string& path, Precision precision) {
  absl::StatusOr<std::string> bytes = ReadFileBytes(path, kMaxModelFileBytes);
  if (!bytes.ok()) return bytes.status();
  absl::StatusOr<LoadedModel> model = LoadModelFromBytes(*std::move(bytes), precision);
  if (!model.ok()) {
    return absl::Status(model.status().code(), absl::StrCat(path, ": ", model.status().message()));
  }
  return model;
}

absl::StatusOr<ModelParamsFile> LoadModelParamsFile(const std::string& path) {
  absl::StatusOr<std::string> bytes = ReadFileBytes(path, kMaxModelFileBytes);
  if (!bytes.ok()) return bytes.status();
  ModelParamsFile out;
  absl::StatusOr<SafetensorsContents> contents = ParseSafetensors(*bytes);
  absl::StatusOr<LoadedModel> model =
      contents.ok()
          ? LoadParsed(*std::move(contents), Sha256Hex(*bytes), Precision::kFp32, &out.params)
          : absl::StatusOr<LoadedModel>(contents.status());
  if (!model.ok()) {
    return absl::Status(model.status().code(), absl::StrCat(path, ": ", model.status().message()));
  }
  out.metadata = std::move(model->metadata);
  out.version = std::move(model->version);
  return out;
}

std::string SerializeModel(const ModelParams<float>& params,
                           std::map<std::string, std::string> metadata) {
  metadata["architecture"] = std::string(ArchitectureName(params.arch));
  metadata["units"] = "ft";
  metadata.erase(kOutputBaseKey);
  if (params.base != OutputBase::kOrigin) {
    metadata[kOutputBaseKey] = std::string(OutputBaseName(params.base));
  }
  return SerializeSafetensors({TensorsFromParams(params), std::move(metadata)});
}

absl::Status SaveModelFile(const std::string& path, const ModelParams<float>& params,
                           std::map<std::string, std::string> metadata) {
  return WriteFileAtomically(path, SerializeModel(params, std::move(metadata)));
}

}  // namespace trajpred
