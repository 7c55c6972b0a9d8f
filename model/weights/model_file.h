// A servable model file: safetensors whose __metadata__ names the architecture, checked in full
// (tensor set and shapes, finite values, a forward pass on a canary scene) before it is used.
#ifndef TRAJPRED_MODEL_WEIGHTS_MODEL_FILE_H_
#define TRAJPRED_MODEL_WEIGHTS_MODEL_FILE_H_

#include <cstddef>
#include <map>
#include <memory>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "model/core/architecture.h"
#include "model/core/model_params.h"
#include "model/core/predictor.h"

namespace trajpred {

struct LoadedModel {
  Architecture architecture;
  std::shared_ptr<const Predictor> predictor;
  std::map<std::string, std::string> metadata;
  std::string version;  // SHA-256 of the file's bytes, hex
};

// Metadata beyond this many bytes (keys and values) is refused, so that a served model's info
// always fits in a reply.
inline constexpr size_t kMaxModelMetadataBytes = 64 << 10;

// Parses and checks a model file's bytes. Errors: InvalidArgument naming the problem. The
// metadata must hold `architecture`, and `units` if present must be "ft".
absl::StatusOr<LoadedModel> LoadModelFromBytes(absl::string_view bytes);
// The same, taking the bytes: they are freed once parsed, so a large file is not held twice.
absl::StatusOr<LoadedModel> LoadModelFromBytes(std::string&& bytes);

// ReadFileBytes + LoadModelFromBytes; errors are prefixed with the path.
absl::StatusOr<LoadedModel> LoadModelFile(const std::string& path);

// Serialises parameters with architecture and units added to `metadata`.
std::string SerializeModel(const ModelParams<float>& params,
                           std::map<std::string, std::string> metadata);
absl::Status SaveModelFile(const std::string& path, const ModelParams<float>& params,
                           std::map<std::string, std::string> metadata);

// A fixed, plausible highway scene (ego-centred feet): lanes 12 ft apart, ~60 ft/s.
std::vector<float> CanaryScene();

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_WEIGHTS_MODEL_FILE_H_
