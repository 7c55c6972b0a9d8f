// A SceneStream call's frames into the stream tracks and the neighbour search. The first byte
// chooses the StreamTracksOptions (small limits, so that they are reached); the rest is a
// sequence of StreamRequest messages, each a 2-byte little-endian length and that many bytes.
// Frames go through the service's steps (DecodeFrame, Ingest, Build). A refused frame
// must leave the tracks unchanged; a built batch must list the frame's vehicles in id order, and
// its scenes must be finite ego-centred feet within the neighbourhood's bounds. Each frame is
// also searched in the columns mode, with made-up Preceding/Following ids.
#include <algorithm>
#include <cmath>

#include "model/scene/neighbours.h"
#include "proto/codec/stream_codec.h"
#include "server/stream/stream_tracks.h"
#include "tests/fuzz/fuzz_util.h"
#include "trajpred/v1/stream.pb.h"

namespace trajpred {
namespace {

using server::StreamBatch;
using server::StreamFrameIn;
using server::StreamTracks;
using server::StreamTracksOptions;

StreamTracksOptions OptionsFor(uint8_t choice) {
  StreamTracksOptions o;
  if ((choice & 1) != 0) {
    o.max_vehicles = 12;
    o.max_tracked = 16;
    o.max_samples_per_vehicle = 20;
  }
  if ((choice & 2) != 0) {
    o.forget_after_us = 0;
    o.jitter_us = 0;
    o.max_gap_us = 0;
  }
  if ((choice & 4) != 0) {
    o.forget_after_us = server::kStreamMaxAbsTimeUs;
    o.jitter_us = server::kStreamMaxAbsTimeUs;
    o.max_gap_us = server::kStreamMaxAbsTimeUs;
  }
  return o;
}

void CheckNeighbours(absl::Span<const VehicleState> frame, int ego, const Neighbours& nb,
                     NeighbourMode mode) {
  FUZZ_CHECK(nb.index[kEgoSlot] == ego && nb.ids[kEgoSlot] == frame[ego].id, "ego slot");
  for (int s = 0; s < kSlots; ++s) {
    if (nb.index[s] == kNoVehicle) {
      FUZZ_CHECK(nb.ids[s] == kNoVehicle, "slot ", s, " has an id but no vehicle");
      continue;
    }
    FUZZ_CHECK(nb.index[s] >= 0 && nb.index[s] < static_cast<int>(frame.size()), "slot ", s,
               " index ", nb.index[s]);
    FUZZ_CHECK(nb.ids[s] == frame[nb.index[s]].id, "slot ", s, " id");
    if (mode == NeighbourMode::kGeometric) {
      const int64_t lane_offset = s / 3 - 1;
      FUZZ_CHECK(int64_t{frame[nb.index[s]].lane} == int64_t{frame[ego].lane} + lane_offset,
                 "slot ", s, " is in lane ", frame[nb.index[s]].lane, ", the ego in ",
                 frame[ego].lane);
    }
  }
}

void CheckBatch(const StreamBatch& batch, const StreamFrameIn& frame) {
  FUZZ_CHECK(batch.frame_id == frame.frame_id && batch.time_us == frame.time_us, "batch label");
  FUZZ_CHECK(batch.vehicles.size() == frame.vehicles.size(), batch.vehicles.size(),
             " vehicles built of ", frame.vehicles.size());
  FUZZ_CHECK(batch.scenes.size() == batch.scene_of.size() * kSceneFloats, "scene count");
  FUZZ_CHECK(batch.ego_scenes.size() == batch.ego_scene_of.size() * kSceneFloats,
             "ego scene count");
  for (size_t i = 0; i < batch.vehicles.size(); ++i) {
    FUZZ_CHECK(i == 0 || batch.vehicles[i - 1].vehicle_id < batch.vehicles[i].vehicle_id,
               "vehicles not sorted by id");
    FUZZ_CHECK(batch.vehicles[i].complete == batch.vehicles[i].reason.empty(),
               "complete disagrees with the reason");
  }
  const double max_ft = server::kStreamMaxDistanceFromEgoMetres / kMetresPerFoot * (1 + 1e-6);
  for (const std::vector<float>* scenes : {&batch.scenes, &batch.ego_scenes}) {
    for (float v : *scenes) {
      FUZZ_CHECK(std::isfinite(v) && std::fabs(v) <= max_ft, "a stream scene holds ", v);
    }
  }
}

void Frame(StreamTracks& tracks, int max_vehicles, const v1::SceneFrame& f) {
  StreamFrameIn in;
  // As the service reads a frame: refused as a whole when its form or count is wrong.
  if (!api::DecodeFrame(f, max_vehicles, &in).ok()) return;
  const int tracked = tracks.tracked();
  if (absl::Status s = tracks.Ingest(in); !s.ok()) {
    FUZZ_CHECK(!s.message().empty(), "an error without a message");
    FUZZ_CHECK(tracks.tracked() == tracked, "a refused frame changed the tracks");
    return;
  }
  CheckBatch(tracks.Build(), in);

  const int n = static_cast<int>(in.vehicles.size());
  std::vector<VehicleState> frame;
  for (int i = 0; i < n; ++i) {
    const server::StreamObservation& v = in.vehicles[i];
    // Made up, but of the frame's own ids (and one 0, none), as NGSIM's columns would be.
    frame.push_back(VehicleState{v.id, v.lane, v.x, v.y, in.vehicles[(i + 1) % n].id,
                                 i == 0 ? 0 : in.vehicles[i - 1].id});
  }
  for (NeighbourMode mode : {NeighbourMode::kGeometric, NeighbourMode::kColumns}) {
    for (int i = 0; i < n; ++i) {
      absl::StatusOr<Neighbours> nb = FindNeighbours(frame, frame[i].id, mode);
      FUZZ_CHECK(nb.ok(), nb.status().ToString());
      CheckNeighbours(frame, i, *nb, mode);
    }
  }
}

}  // namespace
}  // namespace trajpred

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace trajpred;
  if (size == 0) return 0;
  const StreamTracksOptions options = OptionsFor(data[0]);
  StreamTracks tracks(options);
  size_t pos = 1;
  while (pos + 2 <= size) {
    const size_t len = data[pos] | static_cast<size_t>(data[pos + 1]) << 8;
    pos += 2;
    if (len > size - pos) break;
    v1::StreamRequest request;
    const bool parsed = request.ParseFromArray(data + pos, static_cast<int>(len));
    pos += len;
    if (parsed && request.has_frame()) Frame(tracks, options.max_vehicles, request.frame());
  }
  return 0;
}
