// A servable model file: safetensors whose __metadata__ names the architecture, checked in full
// (tensor set and shapes, finite values, a forward pass on a canary scene) before it is used.
#ifndef TRAJPRED_MODEL_WEIGHTS_MODEL_FILE_H_
#define TRAJPRED_MODEL_WEIGHTS_MODEL_FILE_H_

#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "model/core/architecture.h"
#include "model/core/model_params.h"
#include "model/core/predictor.h"
#include "model/core/trained_range.h"
#include "model/kernels/isa.h"

namespace trajpred {

struct LoadedModel {
  Architecture architecture;
  std::shared_ptr<const Predictor> predictor;
  std::map<std::string, std::string> metadata;
  std::string version;                     // SHA-256 of the file's bytes, hex
  Precision precision = Precision::kFp32;  // of the predictor's forward pass
  // The metadata's kTrainedRangeKey (model/core/trained_range.h); nullopt for weights that do
  // not record it, whose scenes are never flagged.
  std::optional<TrainedRange> trained_range;
};

// Metadata beyond this many bytes (keys and values) is refused, so that a served model's info
// always fits in a reply.
inline constexpr size_t kMaxModelMetadataBytes = 64 << 10;

// The metadata entry saying the weights were trained on scenes with empty slots (docs/MODEL.md,
// "Empty slots"): kEmptySlotsKey = kEmptySlotsTrained. Absent, the model was trained on
// complete scenes only, and is still served as before for complete scenes.
inline constexpr char kEmptySlotsKey[] = "empty_slots";
inline constexpr char kEmptySlotsTrained[] = "trained";

// What the network's outputs are relative to (OutputBase, model_params.h): "constant_velocity",
// or absent for the paper's positions. SerializeModel writes it from the parameters.
inline constexpr char kOutputBaseKey[] = "output_base";

// Whether a loaded model's metadata says it was trained with empty slots.
bool TrainedWithEmptySlots(const std::map<std::string, std::string>& metadata);

// Which scenes a model answers, by the slots it reads (docs/MODEL.md, "Empty slots").
enum class SlotUse {
  // It reads the ego's history alone (vanilla_lstm, constant_velocity): its answer is the same
  // whatever the neighbour slots hold, so it needs none of them.
  kEgoOnly,
  // It reads the neighbours and was trained with empty slots: it answers any slot mask.
  kEmptySlots,
  // It reads the neighbours and was trained on complete scenes only: it answers those alone.
  kCompleteScenes,
};

// The architecture says whether the neighbours are read, the metadata how it was trained.
SlotUse SlotUseOf(Architecture architecture, const std::map<std::string, std::string>& metadata);
inline SlotUse SlotUseOf(const LoadedModel& model) {
  return SlotUseOf(model.architecture, model.metadata);
}

// Parses and checks a model file's bytes, and builds its predictor in `precision`
// (model/kernels/isa.h; the canary check below runs in it too). Errors: InvalidArgument naming
// the problem; FailedPrecondition if this CPU cannot run `precision` (MakePredictorIn). The
// metadata must hold `architecture`, `units` if present must be "ft", `empty_slots` if present
// must be "trained", and `trained_range` if present must parse (TrainedRangeOf).
absl::StatusOr<LoadedModel> LoadModelFromBytes(absl::string_view bytes,
                                               Precision precision = Precision::kFp32);
// The same, taking the bytes: they are freed once parsed, so a large file is not held twice.
absl::StatusOr<LoadedModel> LoadModelFromBytes(std::string&& bytes,
                                               Precision precision = Precision::kFp32);

// The largest file LoadModelFile reads: the server's default --max_weights_bytes (the largest
// shipped model is 397 KB).
inline constexpr int64_t kMaxModelFileBytes = int64_t{256} << 20;

// ReadFileBytes (at most kMaxModelFileBytes) + LoadModelFromBytes; errors are prefixed with the
// path.
absl::StatusOr<LoadedModel> LoadModelFile(const std::string& path,
                                          Precision precision = Precision::kFp32);

// A model file's parameters themselves, for training to start from them, checked as
// LoadModelFile checks them.
struct ModelParamsFile {
  ModelParams<float> params;
  std::map<std::string, std::string> metadata;
  std::string version;  // SHA-256 of the file's bytes, hex
};
absl::StatusOr<ModelParamsFile> LoadModelParamsFile(const std::string& path);

// Serialises parameters with architecture and units added to `metadata`.
std::string SerializeModel(const ModelParams<float>& params,
                           std::map<std::string, std::string> metadata);
absl::Status SaveModelFile(const std::string& path, const ModelParams<float>& params,
                           std::map<std::string, std::string> metadata);

// A fixed, plausible highway scene (ego-centred feet): lanes 12 ft apart, ~60 ft/s.
std::vector<float> CanaryScene();

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_WEIGHTS_MODEL_FILE_H_
