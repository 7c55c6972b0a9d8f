// A SceneStream call's frames into the stream tracks and the neighbour search. The first byte
// chooses the StreamTracksOptions (small limits, so that they are reached); the rest is a
// sequence of StreamRequest messages, each a 2-byte little-endian length and that many bytes.
// Frames go through the service's steps (DecodeFrame, Ingest, Build for each SlotUse). A
// refused frame must leave the tracks unchanged; a built batch must list the frame's vehicles in
// id order, its scenes must be finite ego-centred feet within the neighbourhood's bounds, zero
// in their empty slots, and their slot masks must hold the ego and only slots the search filled
// (every slot for a model of complete scenes, the ego alone for one that reads the ego alone);
// a model that reads the ego alone or was trained with empty slots must answer every vehicle
// with its own history. The batch's answers, typed and packed (then unpacked), must be the same
// result. Each frame is also searched in the columns mode, with made-up Preceding/Following ids.
#include <algorithm>
#include <cmath>

#include "model/core/predictor.h"
#include "model/scene/neighbours.h"
#include "model/weights/model_file.h"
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

void CheckBatch(const StreamBatch& batch, const StreamFrameIn& frame, SlotUse use) {
  FUZZ_CHECK(batch.frame_id == frame.frame_id && batch.time_us == frame.time_us, "batch label");
  FUZZ_CHECK(batch.vehicles.size() == frame.vehicles.size(), batch.vehicles.size(),
             " vehicles built of ", frame.vehicles.size());
  FUZZ_CHECK(batch.scenes.size() == batch.scene_of.size() * kSceneFloats, "scene count");
  FUZZ_CHECK(batch.masks.size() == batch.scene_of.size(), "mask count");
  FUZZ_CHECK(CheckSlotMasks(batch.masks).ok(), "a mask the model refuses");
  for (size_t k = 0; k < batch.scene_of.size(); ++k) {
    const server::StreamVehicleScene& v = batch.vehicles[batch.scene_of[k]];
    const SlotMask mask = batch.masks[k];
    FUZZ_CHECK(v.model_scene && v.slot_mask == mask, "scene ", k, " is not its vehicle's");
    FUZZ_CHECK(use != SlotUse::kCompleteScenes || mask == kAllSlots, "an incomplete scene");
    FUZZ_CHECK(use != SlotUse::kEgoOnly || mask == SlotBit(kEgoSlot), "ego-only mask ", mask);
    for (int s = 0; s < kSlots; ++s) {
      FUZZ_CHECK(!SlotPresent(mask, s) || v.neighbour_ids[s] != kNoVehicle, "slot ", s + 1,
                 " is present without a vehicle");
      if (SlotPresent(mask, s)) continue;
      for (int t = 0; t < kHistoryPoints; ++t) {
        FUZZ_CHECK(batch.scenes[k * kSceneFloats + SceneIndex(s, t, 0)] == 0.0f &&
                       batch.scenes[k * kSceneFloats + SceneIndex(s, t, 1)] == 0.0f,
                   "empty slot ", s + 1, " holds values");
      }
    }
  }
  for (const server::StreamVehicleScene& v : batch.vehicles) {
    FUZZ_CHECK(use == SlotUse::kCompleteScenes || v.model_scene == v.ego_history, "vehicle ",
               v.vehicle_id, " has its history but no model scene");
  }
  FUZZ_CHECK(batch.ego_scenes.size() == batch.ego_scene_of.size() * kSceneFloats,
             "ego scene count");
  for (size_t i = 0; i < batch.vehicles.size(); ++i) {
    FUZZ_CHECK(i == 0 || batch.vehicles[i - 1].vehicle_id < batch.vehicles[i].vehicle_id,
               "vehicles not sorted by id");
    FUZZ_CHECK(batch.vehicles[i].model_scene == batch.vehicles[i].reason.empty(),
               "model_scene disagrees with the reason");
  }
  const double max_ft = server::kStreamMaxDistanceFromEgoMetres / kMetresPerFoot * (1 + 1e-6);
  for (const std::vector<float>* scenes : {&batch.scenes, &batch.ego_scenes}) {
    for (float v : *scenes) {
      FUZZ_CHECK(std::isfinite(v) && std::fabs(v) <= max_ft, "a stream scene holds ", v);
    }
  }
}

// The batch answered (futures made up, half of the rest by a fallback) typed and packed: the
// packed result, unpacked, must be the typed one.
void CheckAnswers(const StreamBatch& batch) {
  std::vector<float> futures(batch.scene_of.size() * kFutureFloats);
  for (size_t j = 0; j < futures.size(); ++j) futures[j] = 0.25f * static_cast<float>(j % 97);
  std::vector<float> fallback(batch.ego_scene_of.size() * kFutureFloats, -1.5f);
  v1::ModelRef model, fallback_model;
  model.set_name("model");
  fallback_model.set_name("fallback");
  api::FrameAnswers answers{&batch, futures, &model, fallback, &fallback_model};
  v1::FrameResult typed, packed;
  *typed.mutable_model() = model;
  *packed.mutable_model() = model;
  api::AddFrameAnswers(answers, {}, &typed);
  api::AddFrameAnswers(answers, {true, true}, &packed);
  const absl::Status s = api::UnpackFrameResult(&packed);
  FUZZ_CHECK(s.ok(), s.ToString());
  FUZZ_CHECK(packed.SerializeAsString() == typed.SerializeAsString(),
             "the packed answers unpack to another result");
  for (const v1::VehiclePrediction& p : typed.predictions()) {
    FUZZ_CHECK((p.slot_mask() & SlotBit(kEgoSlot)) != 0, "vehicle ", p.vehicle_id(),
               "'s slot mask lacks the ego");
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
  for (SlotUse use : {SlotUse::kCompleteScenes, SlotUse::kEmptySlots, SlotUse::kEgoOnly}) {
    const StreamBatch batch = tracks.Build(use);
    CheckBatch(batch, in, use);
    CheckAnswers(batch);
  }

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
