// The tracks of one SceneStream (proto/trajpred/v1/stream.proto): whole road frames in, the
// model's ego-centred scenes of every vehicle out. No gRPC and no threads here (the caller
// serialises), so it is tested in-process.
//
// Ingest checks a frame as a whole (time within ±kStreamMaxAbsTimeUs and strictly after the
// previous frame's, ids > 0 and unique, lanes ≥ 0, finite positions within kStreamMaxAbsMetres,
// at most max_vehicles) and refuses it without touching the state, naming the frame and the
// vehicle. Each vehicle keeps only the
// samples its 3 s history still needs; vehicles not seen for `forget_after` are dropped, and
// beyond `max_tracked` the least recently seen go first, so memory is bounded per stream.
//
// Snapshot resamples each vehicle of the newest frame onto the 0.2 s grid ending at that frame's
// time (linear interpolation between the samples around each grid time; a grid time at most
// `jitter` before the first sample takes the first sample), O(n) in the frame's vehicles, and
// copies it out so that the tracks can take more frames meanwhile. BuildStreamBatch then finds
// each vehicle's eight neighbours (geometric mode, the dataset builder's slots, O(n log n) for
// the frame) and writes the ego-centred scene in feet, as a dataset piece holds it, with the
// slots the model reads (SlotUse, model/weights/model_file.h):
//   kEgoOnly          every vehicle with its own gap-free 3 s history; the ego slot alone.
//   kEmptySlots       the same vehicles; each neighbour slot holds its vehicle when that one
//                     has a gap-free 3 s history with every point within
//                     kStreamMaxDistanceFromEgoMetres of the ego now, and is empty otherwise.
//   kCompleteScenes   the vehicles whose nine slots all hold such a vehicle.
// Every other vehicle is listed with the reason.
#ifndef TRAJPRED_SERVER_STREAM_STREAM_TRACKS_H_
#define TRAJPRED_SERVER_STREAM_STREAM_TRACKS_H_

#include <array>
#include <cstdint>
#include <deque>
#include <string>
#include <unordered_map>
#include <vector>

#include "absl/status/status.h"
#include "model/core/scene_layout.h"
#include "model/scene/neighbours.h"
#include "model/weights/model_file.h"

namespace trajpred::server {

// As for unary scenes (proto/codec/scene_codec.h): further from the origin is not a road
// coordinate, and no track of a neighbourhood lies further than this from the ego now (per axis).
inline constexpr double kStreamMaxAbsMetres = 1e7;
inline constexpr double kStreamMaxDistanceFromEgoMetres = 1000.0;
// Frame times beyond ±1e18 µs (±31,700 years) are refused: then the difference of any two
// accepted times, and a time minus any of the options' durations, fits in int64.
inline constexpr int64_t kStreamMaxAbsTimeUs = 1'000'000'000'000'000'000;

struct StreamObservation {
  int32_t id = 0;
  int32_t lane = 0;
  double x = 0;  // metres, caller's frame
  double y = 0;
};

struct StreamFrameIn {
  int64_t frame_id = 0;
  int64_t time_us = 0;
  std::vector<StreamObservation> vehicles;
};

// The durations are ≥ 0 and at most kStreamMaxAbsTimeUs.
struct StreamTracksOptions {
  int max_vehicles = 1000;              // per frame
  int max_tracked = 4000;               // vehicles held at once
  int64_t forget_after_us = 1'000'000;  // not seen for this long: dropped
  int64_t jitter_us = 25'000;           // tolerance at the start of a history
  int64_t max_gap_us = 500'000;         // samples further apart than this break a history
  int max_samples_per_vehicle = 512;    // 3 s at up to ~170 Hz
};

// One vehicle of the newest frame, ready for the model or not.
struct StreamVehicleScene {
  int32_t vehicle_id = 0;
  std::array<int32_t, kSlots> neighbour_ids;  // kNoVehicle (-1) where the search found none
  bool model_scene = false;                   // the model answers it: its scene is in `scenes`
  // The slots its model scene holds (0 when it has none); an empty slot's values are zero.
  SlotMask slot_mask = 0;
  bool ego_history = false;  // it has its own full history
  std::string reason;        // why the model does not answer it
  double origin_x = 0;       // the ego now, metres
  double origin_y = 0;
};

struct StreamBatch {
  int64_t frame_id = 0;
  int64_t time_us = 0;
  std::vector<StreamVehicleScene> vehicles;  // sorted by id
  // Scenes (kSceneFloats each, ego-centred feet) of the vehicles the model answers, in
  // `vehicles` order, and their slot masks.
  std::vector<float> scenes;
  std::vector<SlotMask> masks;
  std::vector<int> scene_of;  // index into `vehicles` of each scene
  // The ego-only scenes of the other vehicles with a full ego history (other slots zero), for
  // a fallback model that reads the ego alone.
  std::vector<float> ego_scenes;
  std::vector<int> ego_scene_of;
};

// The newest frame with every vehicle's grid history, independent of the tracks.
struct StreamSnapshot {
  int64_t frame_id = 0;
  int64_t time_us = 0;
  std::vector<VehicleState> frame;  // sorted by id
  // kHistoryPoints (x, y) per vehicle of `frame`, metres; meaningful where `problems` is empty.
  std::vector<double> histories;
  std::vector<std::string> problems;  // per vehicle: why it has no usable history, or ""
};

// The scenes of every vehicle of the snapshot's frame for a model of `use`. Needs no
// StreamTracks, so it runs on any thread.
StreamBatch BuildStreamBatch(const StreamSnapshot& snapshot, SlotUse use);

// InvalidArgument naming the frame when it has more than `max_vehicles` vehicles: Ingest's check
// of the count, for readers that check a frame before copying it (stream_codec.h).
absl::Status CheckVehicleCount(int64_t frame_id, int64_t vehicles, int max_vehicles);

class StreamTracks {
 public:
  explicit StreamTracks(StreamTracksOptions options = {}) : options_(options) {}

  // InvalidArgument naming the frame (and vehicle) when the frame is refused; state unchanged.
  absl::Status Ingest(const StreamFrameIn& frame);

  // The last ingested frame and its histories, O(n). Empty before the first frame.
  StreamSnapshot Snapshot() const;
  // The scenes of every vehicle of the last ingested frame: BuildStreamBatch(Snapshot(), use).
  StreamBatch Build(SlotUse use = SlotUse::kCompleteScenes) const {
    return BuildStreamBatch(Snapshot(), use);
  }

  int tracked() const { return static_cast<int>(tracks_.size()); }

 private:
  struct Sample {
    int64_t t = 0;
    double x = 0;
    double y = 0;
  };
  struct Track {
    std::deque<Sample> samples;
    int64_t last_seen = 0;
  };
  // Writes the 16 grid points (metres) of `track` ending at `now`; empty string when they exist,
  // otherwise why not.
  std::string History(const Track& track, int64_t now, double* xy) const;
  void Forget(int64_t now);

  const StreamTracksOptions options_;
  bool started_ = false;
  int64_t last_time_ = 0;
  int64_t last_frame_id_ = 0;
  std::vector<VehicleState> frame_;  // the last frame, sorted by id
  std::unordered_map<int32_t, Track> tracks_;
};

}  // namespace trajpred::server

#endif  // TRAJPRED_SERVER_STREAM_STREAM_TRACKS_H_
