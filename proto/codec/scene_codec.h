// The wire ↔ model conversion of docs/API.md: a Scene in metres in the caller's road frame becomes
// the model's ego-centred scene in feet, and a future in feet goes back to the caller's frame.
//
// EncodeScene also validates: a scene with the wrong number of tracks or points, a NaN/Inf or an
// absurd coordinate is reported with the slot (1–9) and point (0–15) that is wrong, and nothing
// is written. The conversion runs in double so that a frame far from its origin loses nothing.
//
// The packed form (PackedScenes, PackedTrajectories) carries the same float64 metres as one
// little-endian byte string; EncodePackedScene checks and converts exactly as EncodeScene does,
// so the two forms give the model the same floats and the caller the same answers to the bit.
#ifndef TRAJPRED_PROTO_CODEC_SCENE_CODEC_H_
#define TRAJPRED_PROTO_CODEC_SCENE_CODEC_H_

#include <optional>
#include <string>

#include "absl/container/flat_hash_map.h"
#include "absl/status/status.h"
#include "absl/strings/string_view.h"
#include "model/core/scene_layout.h"
#include "trajpred/v1/stream.pb.h"
#include "trajpred/v1/trajpred.pb.h"

namespace trajpred::api {

// Coordinates further than this from the frame's origin are not road coordinates.
inline constexpr double kMaxAbsCoordinateMetres = 1e7;
// No track of a nine-vehicle neighbourhood lies this far from the ego now (3 s at 100 m/s is
// 300 m); further means mixed frames or units.
inline constexpr double kMaxDistanceFromEgoMetres = 1000.0;

// The ego's position now (slot 5, last point) in the caller's frame, metres.
struct EgoOrigin {
  double x = 0;
  double y = 0;
};

// What is wrong with one scene. slot is 1–9 or 0, point 0–15 or -1 (see SceneError in the proto).
struct SceneProblem {
  int slot = 0;
  int point = -1;
  std::string message;
};

// Checks `scene` and writes its kSceneFloats model floats to `out`. `label` prefixes messages,
// e.g. "scene" or "scenes[3]".
std::optional<SceneProblem> EncodeScene(const trajpred::v1::Scene& scene, absl::string_view label,
                                        float* out, EgoOrigin* origin);

// Bytes of one scene and one future in the packed form: float64 x, y of every point.
inline constexpr size_t kPackedSceneBytes = kSceneFloats * sizeof(double);
inline constexpr size_t kPackedFutureBytes = kFutureFloats * sizeof(double);

// Checks that `packed` holds `count` whole scenes; `field` names it in the message, e.g.
// "packed_scenes". When `expected_count` is set, count must equal it. INVALID_ARGUMENT if not.
absl::Status CheckPackedScenes(const trajpred::v1::PackedScenes& packed, absl::string_view field,
                               std::optional<int> expected_count);

// EncodeScene for the kPackedSceneBytes at `xy` (one scene of a checked PackedScenes).
std::optional<SceneProblem> EncodePackedScene(const char* xy, absl::string_view label, float* out,
                                              EgoOrigin* origin);

// Appends `scene` to `xy` in the packed form. INVALID_ARGUMENT, naming the slot, when its shape
// is not 9 tracks of 16 points (the packed form has no way to say it).
absl::Status AppendPackedScene(const trajpred::v1::Scene& scene, std::string* xy);

// One row of a PackedVehicles.
struct PackedVehicle {
  int32_t id = 0;
  int32_t lane = 0;
  double x = 0;
  double y = 0;
};

// Checks that `packed` holds `count` whole vehicles; `field` names it in the message.
// INVALID_ARGUMENT if not.
absl::Status CheckPackedVehicles(const trajpred::v1::PackedVehicles& packed,
                                 absl::string_view field);

// Vehicle `i` of a checked `packed`.
PackedVehicle PackedVehicleAt(const trajpred::v1::PackedVehicles& packed, int i);

// Appends `vehicle` to `packed`, counting it.
void AppendPackedVehicle(const PackedVehicle& vehicle, trajpred::v1::PackedVehicles* packed);

// Writes the kFutureFloats model floats of `future` into `out` in the caller's frame, metres.
void DecodeFuture(const float* future, const EgoOrigin& origin, trajpred::v1::Trajectory* out);

// DecodeFuture into the kPackedFutureBytes at `xy`, the same values as little-endian float64.
void DecodePackedFuture(const float* future, const EgoOrigin& origin, char* xy);

// The kPackedFutureBytes at `xy` as a Trajectory: the inverse of DecodePackedFuture.
void UnpackFuture(const char* xy, trajpred::v1::Trajectory* out);

// Appends one streamed prediction to `packed` (the model's future decoded as DecodePackedFuture
// does, the kSlots neighbour ids, the fallback flag), counting it.
void AppendPackedPrediction(int32_t vehicle_id, const float* future, const EgoOrigin& origin,
                            const int32_t* neighbour_ids, bool fallback,
                            trajpred::v1::PackedPredictions* packed);

// Fills a PackedIncomplete row by row, storing each distinct reason text once. Not thread-safe;
// `out` must outlive the writer and not be changed by anyone else meanwhile.
class PackedIncompleteWriter {
 public:
  explicit PackedIncompleteWriter(trajpred::v1::PackedIncomplete* out) : out_(out) {}
  PackedIncompleteWriter(const PackedIncompleteWriter&) = delete;
  PackedIncompleteWriter& operator=(const PackedIncompleteWriter&) = delete;

  // `neighbour_ids`: kSlots ids in slot order.
  void Append(int32_t vehicle_id, const int32_t* neighbour_ids, absl::string_view reason);

 private:
  trajpred::v1::PackedIncomplete* const out_;
  // Views of the texts in out_->reasons(), whose strings do not move as the field grows.
  absl::flat_hash_map<absl::string_view, int32_t> index_of_;
};

// Moves result->packed_predictions into typed `predictions` (models from result->model and the
// packed fallback_model) and result->packed_incomplete into typed `incomplete`, for callers that
// consume messages. INVALID_ARGUMENT naming the field when an array's length does not match its
// `count` or a reason index is out of range; parts that are not packed are left as they are.
absl::Status UnpackFrameResult(trajpred::v1::FrameResult* result);

}  // namespace trajpred::api

#endif  // TRAJPRED_PROTO_CODEC_SCENE_CODEC_H_
