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

#include <cstdint>
#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"
#include "model/core/scene_layout.h"
#include "model/core/trained_range.h"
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
// e.g. "scene" or "scenes[3]". With `mask`, a track without points is an empty slot: *mask gets
// the slots that hold a track (scene_layout.h), an empty slot's floats are zero (never read),
// and an ego track without points is a problem naming slot 5. Without `mask` (a caller that
// serves complete scenes only), every track must have its 16 points.
std::optional<SceneProblem> EncodeScene(const trajpred::v1::Scene& scene, absl::string_view label,
                                        float* out, EgoOrigin* origin, SlotMask* mask = nullptr);

// Bytes of one scene, one future and one slot mask in the packed form: float64 x, y of every
// point; a little-endian uint32 mask.
inline constexpr size_t kPackedSceneBytes = kSceneFloats * sizeof(double);
inline constexpr size_t kPackedFutureBytes = kFutureFloats * sizeof(double);
inline constexpr size_t kPackedSlotMaskBytes = sizeof(uint32_t);

// Checks that `packed` holds `count` whole scenes, and `count` slot masks or none; `field` names
// it in the message, e.g. "packed_scenes". When `expected_count` is set, count must equal it.
// INVALID_ARGUMENT if not.
absl::Status CheckPackedScenes(const trajpred::v1::PackedScenes& packed, absl::string_view field,
                               std::optional<int> expected_count);

// Scene `i`'s slot mask in a checked `packed`, as sent (kAllSlots when it has no slot_masks).
uint32_t PackedSlotMask(const trajpred::v1::PackedScenes& packed, int i);

// EncodeScene for the kPackedSceneBytes at `xy` (one scene of a checked PackedScenes) whose
// slots are `slot_mask` (PackedSlotMask): a clear bit's slot is not read and its floats are zero.
// A mask without the ego's bit is a problem naming slot 5, bits beyond slot 9 one naming no
// slot; a mask that passes is a valid SlotMask.
std::optional<SceneProblem> EncodePackedScene(const char* xy, absl::string_view label, float* out,
                                              EgoOrigin* origin, uint32_t slot_mask = kAllSlots);

// Appends `scene` to `xy` in the packed form. INVALID_ARGUMENT, naming the slot, when its shape
// is not 9 tracks of 16 points (the packed form has no way to say it). With `slot_masks`, a
// track without points is an empty slot as for EncodeScene: its values are written as zero and
// the scene's mask is appended to `slot_masks` (PackedScenes.slot_masks).
absl::Status AppendPackedScene(const trajpred::v1::Scene& scene, std::string* xy,
                               std::string* slot_masks = nullptr);

// Writes the kFutureFloats model floats of `future` into `out` in the caller's frame, metres.
void DecodeFuture(const float* future, const EgoOrigin& origin, trajpred::v1::Trajectory* out);

// DecodeFuture into the kPackedFutureBytes at `xy`, the same values as little-endian float64.
void DecodePackedFuture(const float* future, const EgoOrigin& origin, char* xy);

// The kPackedFutureBytes at `xy` as a Trajectory: the inverse of DecodePackedFuture.
void UnpackFuture(const char* xy, trajpred::v1::Trajectory* out);

// The range flags of one model scene (kSceneFloats, ego-centred feet) under `range`: 0 when
// `range` is null (a model that records none).
RangeFlags RangeFlagsOf(const TrainedRange* range, const float* scene);

// Appends to `out` one RangeExcess per quantity of `flags`, with `scene`'s values and `range`'s
// bounds: the typed answers' range_excess.
void AddRangeExcesses(const TrainedRange& range, const float* scene, RangeFlags flags,
                      google::protobuf::RepeatedPtrField<trajpred::v1::RangeExcess>* out);

// Appends one RangeExcess per quantity of `flags` naming the quantity alone, value and bounds NaN:
// a typed answer rebuilt from packed range flags, which carry no values.
void AddPackedRangeExcesses(RangeFlags flags,
                            google::protobuf::RepeatedPtrField<trajpred::v1::RangeExcess>* out);

}  // namespace trajpred::api

#endif  // TRAJPRED_PROTO_CODEC_SCENE_CODEC_H_
