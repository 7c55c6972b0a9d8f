// The SceneStream wire (proto/trajpred/v1/stream.proto, docs/API.md) ↔ the stream's tracks
// (server/stream/stream_tracks.h): a SceneFrame, its vehicles typed or packed, becomes the
// frame the tracks ingest, and a predicted frame's answers become its FrameResult, typed or
// packed (packed_results, packed_incomplete). UnpackFrameResult turns a packed result back into
// the typed one, for callers that consume messages. No gRPC here.
//
// The packed arrays are little-endian (int32 ids, float64 metres) and carry the typed form's
// values to the bit: a frame decodes to the same observations either way, and a frame's answers
// unpack to the typed result they would have been.
#ifndef TRAJPRED_PROTO_CODEC_STREAM_CODEC_H_
#define TRAJPRED_PROTO_CODEC_STREAM_CODEC_H_

#include <cstdint>

#include "absl/container/flat_hash_map.h"
#include "absl/status/status.h"
#include "absl/strings/string_view.h"
#include "absl/types/span.h"
#include "model/core/scene_layout.h"
#include "model/core/trained_range.h"
#include "proto/codec/scene_codec.h"
#include "server/stream/stream_tracks.h"
#include "trajpred/v1/stream.pb.h"

namespace trajpred::api {

// `frame`'s id, time and vehicles (in the frame's order, typed or packed) into `out`, which is
// overwritten. INVALID_ARGUMENT naming the frame when it sets both vehicles and packed_vehicles,
// when its packed arrays do not hold `count` vehicles, or when it has more than `max_vehicles`
// (CheckVehicleCount): all checked before a vehicle is copied, so an absurd frame costs nothing
// more. The values themselves are StreamTracks::Ingest's to check.
absl::Status DecodeFrame(const trajpred::v1::SceneFrame& frame, int max_vehicles,
                         server::StreamFrameIn* out);

// Which forms a stream's results take (StreamConfig.packed_results, .packed_incomplete).
struct ResultForm {
  bool packed_predictions = false;
  bool packed_incomplete = false;
};

// What a frame's prediction gave: its batch; the model's futures of the batch's model scenes
// (kFutureFloats each, in scene_of order) and the ModelRef that answered them; and, when a
// fallback answered, its futures of the other vehicles with an ego history (in ego_scene_of
// order) and its ModelRef. All must outlive the call they are passed to.
struct FrameAnswers {
  const server::StreamBatch* batch = nullptr;
  absl::Span<const float> futures;
  const trajpred::v1::ModelRef* model = nullptr;
  absl::Span<const float> fallback_futures;                // empty: no fallback answers
  const trajpred::v1::ModelRef* fallback_model = nullptr;  // set when fallback_futures is not
  // The trained ranges of the model and the fallback (LoadedModel::trained_range); null: the
  // model records none, and its answers are never flagged.
  const TrainedRange* range = nullptr;
  const TrainedRange* fallback_range = nullptr;
};

// How many answers AddFrameAnswers flagged outside the trained range, by who answered.
struct RangeCounts {
  int64_t model = 0;
  int64_t fallback = 0;
};

// Adds every vehicle of `answers.batch` to `result`, in the batch's (id) order and in `form`: a
// prediction (in the caller's frame, metres, with its model scene's slot mask) for each vehicle
// with a model scene and each other one the fallback answered (marked fallback, slot mask the
// ego alone), and an incomplete entry with its reason for each vehicle without a model scene.
// Each prediction whose scene's ego is outside its model's trained range is flagged
// (outside_trained_range and range_excess, or the packed range flags); the counts are returned.
// The rest of `result` (ids, skipped frames, model) is the caller's.
RangeCounts AddFrameAnswers(const FrameAnswers& answers, ResultForm form,
                            trajpred::v1::FrameResult* result);

// Removes from `result` everything AddFrameAnswers adds (the rest is kept): for a result that
// cannot be sent whole.
void ClearFrameAnswers(trajpred::v1::FrameResult* result);

// Bytes one vehicle's row of PackedPredictions takes: its id, future, neighbour ids, fallback
// flag, slot mask and range flags.
inline constexpr int64_t kPackedPredictionRowBytes =
    sizeof(int32_t) + kPackedFutureBytes + kSlots * sizeof(int32_t) + 1 + sizeof(uint32_t) + 1;

// At most how many bytes the FrameResult of a frame of `vehicles` vehicles takes when the model
// predicts every one of them and the results are packed (packed_results), with model names of at
// most `model_name_bytes`: `vehicles` rows of kPackedPredictionRowBytes and under 1 KiB plus the
// two ModelRefs' names for the rest (ids and times, 64 skipped frame ids, the ModelRefs'
// versions and architectures, tags and lengths). What a server's message limit must hold to
// answer its largest frames in the smallest form.
int64_t PackedFrameResultBytes(int64_t vehicles, size_t model_name_bytes);

// `result`'s error: `status`'s code and message, as they are.
void SetFrameError(const absl::Status& status, trajpred::v1::FrameResult* result);

// Moves result->packed_predictions into typed `predictions` (models from result->model and the
// packed fallback_model) and result->packed_incomplete into typed `incomplete`, for callers that
// consume messages; a row's range flags become its outside_trained_range and range_excess naming
// the quantities, their values NaN (the packed form carries none). An empty
// outside_trained_range array (a server older than it) flags nothing. INVALID_ARGUMENT naming
// the field when an array's length does not match its `count` or a reason index is out of range;
// parts that are not packed are left as they are.
absl::Status UnpackFrameResult(trajpred::v1::FrameResult* result);

// The packed arrays row by row, for the functions above and for callers that build or read
// packed messages themselves (clients, tests).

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

// Appends one prediction to `packed` (the model's future decoded as DecodePackedFuture does, the
// kSlots neighbour ids, the fallback flag, the slot mask, the range flags), counting it:
// AddFrameAnswers's packed row.
void AppendPackedPrediction(int32_t vehicle_id, const float* future, const EgoOrigin& origin,
                            const int32_t* neighbour_ids, bool fallback, SlotMask slot_mask,
                            RangeFlags range_flags, trajpred::v1::PackedPredictions* packed);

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

}  // namespace trajpred::api

#endif  // TRAJPRED_PROTO_CODEC_STREAM_CODEC_H_
