// Raw request bytes through the server's path: a PredictRequest (first byte even) or a
// BatchPredictRequest (odd) parsed from the rest, every scene checked and encoded by the wire
// codec, the valid ones predicted by the model bits 1–2 of the first byte choose (constant
// velocity, a cnn_lstm or a vanilla_lstm with PyTorch's initialisation) and decoded back.
// A refused scene must name a slot and point in range and leave the model input untouched; an
// accepted one must give the model finite, ego-centred feet within the codec's bounds, and the
// model finite futures.
#include <cmath>
#include <memory>

#include "absl/types/span.h"
#include "model/core/predictor.h"
#include "proto/codec/scene_codec.h"
#include "tests/fuzz/fuzz_util.h"

namespace trajpred {
namespace {

// The server's default --max_batch_scenes: it refuses larger batches before decoding them.
constexpr int kMaxBatchScenes = 4096;
constexpr float kUntouched = 12345.0f;

const Predictor& ModelFor(uint8_t choice) {
  static const auto* const kModels = [] {
    auto* models = new std::vector<std::unique_ptr<Predictor>>;
    models->push_back(MakeConstantVelocityPredictor());
    models->push_back(MakePredictor(InitParams(Architecture::kCnnLstm, 7)));
    models->push_back(MakePredictor(InitParams(Architecture::kVanillaLstm, 7)));
    return models;
  }();
  return *(*kModels)[choice % kModels->size()];
}

void PredictScenes(const google::protobuf::RepeatedPtrField<v1::Scene>& scenes,
                   const Predictor& model) {
  std::vector<float> encoded;
  std::vector<api::EgoOrigin> origins;
  std::vector<float> one(kSceneFloats);
  // Beyond this the ego's own position is nonsense; the codec refuses it first.
  const double max_ft = api::kMaxDistanceFromEgoMetres / kMetresPerFoot * (1 + 1e-6);
  for (int i = 0; i < scenes.size(); ++i) {
    std::fill(one.begin(), one.end(), kUntouched);
    api::EgoOrigin origin;
    const std::optional<api::SceneProblem> problem =
        api::EncodeScene(scenes[i], absl::StrCat("scenes[", i, "]"), one.data(), &origin);
    if (problem) {
      FUZZ_CHECK(problem->slot >= 0 && problem->slot <= kSlots, "slot ", problem->slot);
      FUZZ_CHECK(problem->point >= -1 && problem->point < kHistoryPoints, "point ", problem->point);
      FUZZ_CHECK(!problem->message.empty(), "a problem without a message");
      for (float v : one) FUZZ_CHECK(v == kUntouched, "a refused scene wrote the model input");
      continue;
    }
    for (float v : one) {
      FUZZ_CHECK(std::isfinite(v) && std::fabs(v) <= max_ft, "an accepted scene encodes ", v);
    }
    FUZZ_CHECK(std::isfinite(origin.x) && std::isfinite(origin.y), "a non-finite origin");
    encoded.insert(encoded.end(), one.begin(), one.end());
    origins.push_back(origin);
  }
  std::vector<float> futures(origins.size() * kFutureFloats);
  const absl::Status s = model.Predict(encoded, absl::MakeSpan(futures));
  FUZZ_CHECK(s.ok(), s.ToString());
  for (size_t k = 0; k < origins.size(); ++k) {
    const float* future = futures.data() + k * kFutureFloats;
    for (size_t j = 0; j < kFutureFloats; ++j) {
      FUZZ_CHECK(std::isfinite(future[j]), "scene ", k, " predicts ", future[j]);
    }
    v1::Trajectory trajectory;
    api::DecodeFuture(future, origins[k], &trajectory);
    FUZZ_CHECK(trajectory.points_size() == kFuturePoints, trajectory.points_size(), " points");
  }
}

}  // namespace
}  // namespace trajpred

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace trajpred;
  if (size == 0) return 0;
  const Predictor& model = ModelFor(static_cast<uint8_t>(data[0] >> 1));
  const auto* body = data + 1;
  const int body_size = static_cast<int>(size - 1);
  if ((data[0] & 1) == 0) {
    v1::PredictRequest request;
    if (!request.ParseFromArray(body, body_size)) return 0;
    google::protobuf::RepeatedPtrField<v1::Scene> one;
    *one.Add() = request.scene();
    PredictScenes(one, model);
  } else {
    v1::BatchPredictRequest request;
    if (!request.ParseFromArray(body, body_size)) return 0;
    if (request.scenes_size() > kMaxBatchScenes) return 0;
    PredictScenes(request.scenes(), model);
  }
  return 0;
}
