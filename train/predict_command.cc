// `trajpred predict`: one scene through one model, printed as a table in feet and metres.
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "model/weights/model_file.h"
#include "train/args.h"
#include "train/commands.h"

namespace trajpred {
namespace {

const std::vector<FlagSpec>& Flags() {
  static const std::vector<FlagSpec> kFlags = {
      {"weights", "model file (safetensors); without it, the constant-velocity baseline", ""},
      {"scene", "JSON file: {\"scene\": [[[x, y] ×16] ×9]}, ego-centred feet; default: an example",
       ""},
      {"help", "print this help", "", false, true},
  };
  return kFlags;
}

absl::StatusOr<std::vector<float>> ReadSceneJson(const std::string& path) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot open '", path, "'"));
  nlohmann::json json = nlohmann::json::parse(in, nullptr, false);
  if (json.is_discarded() || !json.contains("scene") || !json["scene"].is_array()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": expected {\"scene\": [9 tracks]}"));
  }
  const nlohmann::json& tracks = json["scene"];
  if (tracks.size() != kSlots) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": scene has ", tracks.size(), " tracks, expected 9"));
  }
  std::vector<float> scene(kSceneFloats);
  for (int s = 0; s < kSlots; ++s) {
    if (!tracks[s].is_array() || tracks[s].size() != kHistoryPoints) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": slot ", s + 1, " needs 16 points"));
    }
    for (int t = 0; t < kHistoryPoints; ++t) {
      const nlohmann::json& p = tracks[s][t];
      if (!p.is_array() || p.size() != 2 || !p[0].is_number() || !p[1].is_number()) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": slot ", s + 1, " point ", t, " is not [x, y]"));
      }
      scene[SceneIndex(s, t, 0)] = p[0].get<float>();
      scene[SceneIndex(s, t, 1)] = p[1].get<float>();
    }
  }
  return scene;
}

}  // namespace

int PredictCommand(int argc, char** argv, int first) {
  absl::StatusOr<Args> args = Args::Parse(argc, argv, first, Flags());
  if (!args.ok() || args->Has("help")) {
    if (!args.ok())
      std::fprintf(stderr, "trajpred predict: %s\n", std::string(args.status().message()).c_str());
    std::printf("usage: trajpred predict [flags]\n%s", Args::Usage(Flags()).c_str());
    return args.ok() ? 0 : 2;
  }
  std::shared_ptr<const Predictor> predictor;
  std::string model_name = "constant_velocity (baseline)";
  if (args->Has("weights")) {
    absl::StatusOr<LoadedModel> model = LoadModelFile(args->Get("weights"));
    if (!model.ok()) {
      std::fprintf(stderr, "trajpred predict: %s\n", model.status().ToString().c_str());
      return 1;
    }
    predictor = model->predictor;
    model_name =
        absl::StrCat(ArchitectureName(model->architecture), " ", model->version.substr(0, 12));
  } else {
    predictor = MakeConstantVelocityPredictor();
  }
  std::vector<float> scene = CanaryScene();
  if (args->Has("scene")) {
    absl::StatusOr<std::vector<float>> read = ReadSceneJson(args->Get("scene"));
    if (!read.ok()) {
      std::fprintf(stderr, "trajpred predict: %s\n", read.status().ToString().c_str());
      return 1;
    }
    scene = *std::move(read);
  }
  std::vector<float> future(kFutureFloats);
  if (absl::Status s = predictor->Predict(scene, absl::MakeSpan(future)); !s.ok()) {
    std::fprintf(stderr, "trajpred predict: %s\n", s.ToString().c_str());
    return 1;
  }
  std::printf("model: %s\nego future (ego-centred; x lateral, y longitudinal):\n",
              model_name.c_str());
  std::printf("%6s %10s %10s %10s %10s\n", "t (s)", "x (ft)", "y (ft)", "x (m)", "y (m)");
  for (int k = 0; k < kFuturePoints; ++k) {
    const float x = future[FutureIndex(k, 0)], y = future[FutureIndex(k, 1)];
    std::printf("%6.1f %10.3f %10.3f %10.3f %10.3f\n", kFutureStepSeconds * (k + 1), x, y,
                x * kMetresPerFoot, y * kMetresPerFoot);
  }
  return 0;
}

}  // namespace trajpred
