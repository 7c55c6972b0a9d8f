// Raw request bytes through the server's path: a PredictRequest (first byte even) or a
// BatchPredictRequest (odd) parsed from the rest, every scene checked and encoded by the wire
// codec, the valid ones predicted by the model bits 1–2 of the first byte choose (constant
// velocity, a cnn_lstm or a vanilla_lstm with PyTorch's initialisation) and decoded back.
// A refused scene must name a slot and point in range and leave the model input untouched; an
// accepted one must give the model finite, ego-centred feet within the codec's bounds, and the
// model finite futures. A typed track without points is an empty slot, whose floats must be
// zero and whose bit is clear in the mask given to the model. A request's packed scenes go the
// same way once their length checks, with their slot_masks; and every well-shaped typed scene,
// packed with its mask, must be refused or encoded exactly as it was.
#include <cmath>
#include <cstring>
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

// The packed form of `scene`, when it has one, must give the same verdict and floats.
void CheckPackedTwin(const v1::Scene& scene, absl::string_view label,
                     const std::optional<api::SceneProblem>& problem,
                     const std::vector<float>& encoded, const api::EgoOrigin& origin,
                     SlotMask mask) {
  std::string xy, masks;
  if (!api::AppendPackedScene(scene, &xy, &masks).ok()) {
    FUZZ_CHECK(problem.has_value(), "a scene the codec accepts does not pack");
    return;
  }
  FUZZ_CHECK(xy.size() == api::kPackedSceneBytes, xy.size(), " packed bytes");
  FUZZ_CHECK(masks.size() == api::kPackedSlotMaskBytes, masks.size(), " mask bytes");
  v1::PackedScenes one;
  one.set_count(1);
  *one.mutable_slot_masks() = masks;
  const uint32_t packed_mask = api::PackedSlotMask(one, 0);
  FUZZ_CHECK(problem.has_value() || packed_mask == mask, "packed mask ", packed_mask, " typed ",
             mask);
  std::vector<float> packed(kSceneFloats, kUntouched);
  api::EgoOrigin packed_origin;
  const std::optional<api::SceneProblem> packed_problem =
      api::EncodePackedScene(xy.data(), label, packed.data(), &packed_origin, packed_mask);
  FUZZ_CHECK(packed_problem.has_value() == problem.has_value(), "the two forms disagree");
  if (problem) {
    FUZZ_CHECK(packed_problem->slot == problem->slot && packed_problem->point == problem->point &&
                   packed_problem->message == problem->message,
               "packed: ", packed_problem->message, " typed: ", problem->message);
    return;
  }
  FUZZ_CHECK(std::memcmp(packed.data(), encoded.data(), kSceneFloats * sizeof(float)) == 0,
             "the packed form encodes other floats");
  FUZZ_CHECK(std::memcmp(&packed_origin, &origin, sizeof(origin)) == 0, "another origin");
}

// The typed `scenes`, or when `packed` is set its scenes.
void PredictScenes(const google::protobuf::RepeatedPtrField<v1::Scene>& scenes,
                   const Predictor& model, const v1::PackedScenes* packed = nullptr) {
  const char* packed_xy = packed != nullptr ? packed->xy().data() : nullptr;
  std::vector<float> encoded;
  std::vector<SlotMask> masks;
  std::vector<api::EgoOrigin> origins;
  std::vector<float> one(kSceneFloats);
  // Beyond this the ego's own position is nonsense; the codec refuses it first.
  const double max_ft = api::kMaxDistanceFromEgoMetres / kMetresPerFoot * (1 + 1e-6);
  const int n = packed != nullptr ? packed->count() : scenes.size();
  for (int i = 0; i < n; ++i) {
    std::fill(one.begin(), one.end(), kUntouched);
    api::EgoOrigin origin;
    const std::string label = absl::StrCat("scenes[", i, "]");
    SlotMask mask = kAllSlots;
    std::optional<api::SceneProblem> problem;
    if (packed != nullptr) {
      const uint32_t wire_mask = api::PackedSlotMask(*packed, i);
      problem = api::EncodePackedScene(packed_xy + i * api::kPackedSceneBytes, label, one.data(),
                                       &origin, wire_mask);
      mask = static_cast<SlotMask>(wire_mask);
    } else {
      problem = api::EncodeScene(scenes[i], label, one.data(), &origin, &mask);
      CheckPackedTwin(scenes[i], label, problem, one, origin, mask);
    }
    if (problem) {
      FUZZ_CHECK(problem->slot >= 0 && problem->slot <= kSlots, "slot ", problem->slot);
      FUZZ_CHECK(problem->point >= -1 && problem->point < kHistoryPoints, "point ", problem->point);
      FUZZ_CHECK(!problem->message.empty(), "a problem without a message");
      for (float v : one) FUZZ_CHECK(v == kUntouched, "a refused scene wrote the model input");
      continue;
    }
    FUZZ_CHECK(CheckSlotMasks({mask}).ok(), "an accepted scene has mask ", mask);
    for (size_t j = 0; j < kSceneFloats; ++j) {
      const float v = one[j];
      FUZZ_CHECK(std::isfinite(v) && std::fabs(v) <= max_ft, "an accepted scene encodes ", v);
      const int slot = static_cast<int>(j / (kHistoryPoints * kCoords));
      FUZZ_CHECK(SlotPresent(mask, slot) || v == 0.0f, "empty slot ", slot + 1, " holds ", v);
    }
    FUZZ_CHECK(std::isfinite(origin.x) && std::isfinite(origin.y), "a non-finite origin");
    encoded.insert(encoded.end(), one.begin(), one.end());
    masks.push_back(mask);
    origins.push_back(origin);
  }
  std::vector<float> futures(origins.size() * kFutureFloats);
  const absl::Status s = model.Predict(encoded, masks, absl::MakeSpan(futures));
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
    if (request.has_packed_scene() &&
        api::CheckPackedScenes(request.packed_scene(), "packed_scene", 1).ok()) {
      PredictScenes(one, model, &request.packed_scene());
    }
  } else {
    v1::BatchPredictRequest request;
    if (!request.ParseFromArray(body, body_size)) return 0;
    if (request.scenes_size() > kMaxBatchScenes) return 0;
    PredictScenes(request.scenes(), model);
    const v1::PackedScenes& packed_scenes = request.packed_scenes();
    if (packed_scenes.count() <= kMaxBatchScenes &&
        api::CheckPackedScenes(packed_scenes, "packed_scenes", std::nullopt).ok()) {
      PredictScenes(request.scenes(), model, &packed_scenes);
    }
  }
  return 0;
}
