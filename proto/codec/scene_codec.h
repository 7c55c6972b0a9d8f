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
// The SceneStream's messages are stream_codec.h's.
#ifndef TRAJPRED_PROTO_CODEC_SCENE_CODEC_H_
#define TRAJPRED_PROTO_CODEC_SCENE_CODEC_H_

#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"
#include "model/core/scene_layout.h"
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

// Writes the kFutureFloats model floats of `future` into `out` in the caller's frame, metres.
void DecodeFuture(const float* future, const EgoOrigin& origin, trajpred::v1::Trajectory* out);

// DecodeFuture into the kPackedFutureBytes at `xy`, the same values as little-endian float64.
void DecodePackedFuture(const float* future, const EgoOrigin& origin, char* xy);

// The kPackedFutureBytes at `xy` as a Trajectory: the inverse of DecodePackedFuture.
void UnpackFuture(const char* xy, trajpred::v1::Trajectory* out);

}  // namespace trajpred::api

#endif  // TRAJPRED_PROTO_CODEC_SCENE_CODEC_H_
