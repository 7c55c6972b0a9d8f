// `trajpred predict`: one scene through one model. The scene file is the client's and the
// server's format, converted and checked by the wire codec, so a scene this command accepts is
// one the server accepts, and the future comes back in the scene's own frame.
#include <cmath>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "model/core/predictor.h"
#include "model/core/scene_layout.h"
#include "model/core/trained_range.h"
#include "model/weights/model_file.h"
#include "proto/codec/scene_codec.h"
#include "train/commands.h"
#include "train/shared_flags.h"
#include "trajpred/v1/trajpred.pb.h"
#include "util/file_io.h"

ABSL_FLAG(std::string, scene, "",
          "JSON scene file, metres in any fixed road frame (the client's format): "
          "{\"tracks\": [[[x, y], ... 16 points at 0.2 s, oldest first], ... 9 tracks in slot "
          "order, the ego 5th]}, x lateral, y along the road; without it, a built-in example "
          "in ego-centred metres");

namespace trajpred {
namespace {

constexpr char kName[] = "predict";
// One scene is about 3 KB of JSON (examples/scene.json: 2.9 KB).
constexpr int64_t kMaxSceneFileBytes = 1 << 20;

// Only the JSON structure is checked here; counts and values are the codec's, as on the server.
absl::StatusOr<v1::Scene> ReadSceneJson(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFileBytes(path, kMaxSceneFileBytes);
  if (!text.ok()) {
    return absl::Status(text.status().code(), absl::StrCat("--scene: ", text.status().message()));
  }
  const nlohmann::json json = nlohmann::json::parse(*text, nullptr, /*allow_exceptions=*/false);
  if (json.is_discarded()) return absl::InvalidArgumentError(absl::StrCat(path, ": not JSON"));
  if (!json.is_object() || !json.contains("tracks") || !json["tracks"].is_array()) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": expected {\"tracks\": [9 tracks of 16 [x, y] points]}"));
  }
  v1::Scene scene;
  int slot = 0;
  for (const nlohmann::json& track : json["tracks"]) {
    ++slot;
    if (!track.is_array()) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": slot ", slot, " is not an array"));
    }
    v1::Track* out = scene.add_tracks();
    int point = 0;
    for (const nlohmann::json& p : track) {
      if (!p.is_array() || p.size() != 2 || !p[0].is_number() || !p[1].is_number()) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": slot ", slot, " point ", point, " is not [x, y]"));
      }
      v1::Point* q = out->add_points();
      q->set_x(p[0].get<double>());
      q->set_y(p[1].get<double>());
      ++point;
    }
  }
  return scene;
}

// The built-in example in the wire's form: the canary scene in ego-centred metres.
v1::Scene ExampleScene() {
  const std::vector<float> feet = CanaryScene();
  v1::Scene scene;
  for (int s = 0; s < kSlots; ++s) {
    v1::Track* track = scene.add_tracks();
    for (int t = 0; t < kHistoryPoints; ++t) {
      v1::Point* p = track->add_points();
      p->set_x(feet[SceneIndex(s, t, 0)] * kMetresPerFoot);
      p->set_y(feet[SceneIndex(s, t, 1)] * kMetresPerFoot);
    }
  }
  return scene;
}

int Run(const std::vector<std::string>& args) {
  if (int code; StrayArgument(kName, args, &code)) return code;
  const std::vector<std::string> weights = absl::GetFlag(FLAGS_weights);
  if (weights.size() > 1) {
    return CommandUsageError(kName,
                             absl::StrCat("--weights takes one file here, got ", weights.size()));
  }
  absl::StatusOr<Precision> precision = ParsePrecision(absl::GetFlag(FLAGS_precision));
  if (!precision.ok()) {
    return CommandUsageError(kName, absl::StrCat("--precision: ", precision.status().message()));
  }
  std::shared_ptr<const Predictor> predictor;
  std::string model_name = "constant_velocity (baseline)";
  std::optional<TrainedRange> range;
  if (!weights.empty()) {
    absl::StatusOr<LoadedModel> model = LoadModelFile(weights[0], *precision);
    if (!model.ok()) return CommandFailure(kName, model.status().ToString());
    predictor = model->predictor;
    range = model->trained_range;
    if (!range) {
      std::fprintf(stderr,
                   "trajpred predict: note: %s records no trained range (%s absent: trained "
                   "before it was recorded), so the scene is not checked against it\n",
                   weights[0].c_str(), kTrainedRangeKey);
    }
    model_name =
        absl::StrCat(ArchitectureName(model->architecture), " ", model->version.substr(0, 12),
                     model->precision == Precision::kBf16 ? " in bf16" : "");
  } else {
    predictor = MakeConstantVelocityPredictor();
  }
  v1::Scene wire = ExampleScene();
  const std::string scene_path = absl::GetFlag(FLAGS_scene);
  if (!scene_path.empty()) {
    absl::StatusOr<v1::Scene> read = ReadSceneJson(scene_path);
    if (!read.ok()) return CommandFailure(kName, read.status().message());
    wire = *std::move(read);
  }
  std::vector<float> scene(kSceneFloats);
  api::EgoOrigin origin;
  if (std::optional<api::SceneProblem> problem = api::EncodeScene(
          wire, scene_path.empty() ? "scene" : scene_path, scene.data(), &origin)) {
    return CommandFailure(kName, problem->message);
  }
  std::vector<float> future(kFutureFloats);
  if (absl::Status s = predictor->Predict(scene, absl::MakeSpan(future)); !s.ok()) {
    return CommandFailure(kName, s.ToString());
  }
  for (int k = 0; k < kFuturePoints; ++k) {
    if (!std::isfinite(future[FutureIndex(k, 0)]) || !std::isfinite(future[FutureIndex(k, 1)])) {
      return CommandFailure(kName, absl::StrCat(model_name, " predicted a non-finite point at ",
                                                kFutureStepSeconds * (k + 1),
                                                " s: the weights or the scene are unusable"));
    }
  }
  if (range) {
    const RangeFlags flags = CheckTrainedRange(*range, scene.data());
    for (const RangeExcess& e : RangeExcesses(*range, scene.data(), flags)) {
      std::fprintf(stderr,
                   "trajpred predict: warning: the scene's %s; the prediction is an "
                   "extrapolation\n",
                   DescribeExcess(e).c_str());
    }
  }
  v1::Trajectory trajectory;
  api::DecodeFuture(future.data(), origin, &trajectory);
  std::printf(
      "model: %s\nego future: x, y in metres in the scene's frame; dx, dy in feet from the ego "
      "now (the model's frame)\n",
      model_name.c_str());
  std::printf("%6s %12s %12s %10s %10s\n", "t (s)", "x (m)", "y (m)", "dx (ft)", "dy (ft)");
  for (int k = 0; k < kFuturePoints; ++k) {
    std::printf("%6.1f %12.3f %12.3f %10.3f %10.3f\n", kFutureStepSeconds * (k + 1),
                trajectory.points(k).x(), trajectory.points(k).y(), future[FutureIndex(k, 0)],
                future[FutureIndex(k, 1)]);
  }
  return 0;
}

}  // namespace

Command PredictCommand() {
  return {kName,
          "predict one scene (a JSON file or a built-in example) with a weights file",
          "usage: trajpred predict [--weights=FILE] [--scene=FILE] [--precision=fp32|bf16]\n"
          "Predicts the ego's next 5 s (10 points at 0.5 s) from one scene; a scene the server "
          "would refuse is refused with the same message. A warning on stderr names each "
          "quantity of the ego's motion outside the range the weights were trained on.",
          {"weights", "scene", "precision"},
          Run};
}

}  // namespace trajpred
