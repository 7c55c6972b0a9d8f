#include "proto/codec/stream_codec.h"

#include <initializer_list>
#include <optional>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "model/core/scene_layout.h"
#include "proto/codec/little_endian.h"
#include "proto/codec/scene_codec.h"

namespace trajpred::api {
namespace {

static_assert(server::kStreamMaxAbsMetres == kMaxAbsCoordinateMetres &&
                  server::kStreamMaxDistanceFromEgoMetres == kMaxDistanceFromEgoMetres,
              "streamed frames and unary scenes accept the same coordinates");

// Appends `n` values to a little-endian int32 array.
void AppendInt32s(const int32_t* values, int n, std::string* out) {
  const size_t at = out->size();
  out->resize(at + static_cast<size_t>(n) * sizeof(int32_t));
  for (int i = 0; i < n; ++i) StoreInt32(values[i], out->data() + at + i * sizeof(int32_t));
}

// Row `row` of a little-endian int32 array of kSlots columns (neighbour ids), into `out`.
void AddNeighbourRow(const std::string& ids, int64_t row,
                     google::protobuf::RepeatedField<int32_t>* out) {
  out->Reserve(kSlots);
  for (int s = 0; s < kSlots; ++s) {
    out->Add(LoadInt32(ids.data() + (row * kSlots + s) * sizeof(int32_t)));
  }
}

// One array of a packed message: `field` holds `bytes`, and each of its rows takes `row_bytes`.
struct PackedArray {
  absl::string_view field;
  size_t bytes;
  size_t row_bytes;
};

// INVALID_ARGUMENT naming `message`.field when `count` is negative or an array's length is not
// `count` rows.
absl::Status CheckPackedArrays(absl::string_view message, int64_t count,
                               std::initializer_list<PackedArray> arrays) {
  if (count < 0) return absl::InvalidArgumentError(absl::StrCat(message, ".count is ", count));
  for (const PackedArray& a : arrays) {
    if (a.bytes != static_cast<uint64_t>(count) * a.row_bytes) {
      return absl::InvalidArgumentError(absl::StrCat(message, ".", a.field, " holds ", a.bytes,
                                                     " bytes; count ", count, " needs ",
                                                     static_cast<uint64_t>(count) * a.row_bytes));
    }
  }
  return absl::OkStatus();
}

absl::Status UnpackPredictions(v1::FrameResult* result) {
  if (!result->has_packed_predictions()) return absl::OkStatus();
  const v1::PackedPredictions& packed = result->packed_predictions();
  const int64_t n = packed.count();
  if (absl::Status s = CheckPackedArrays(
          "packed_predictions", n,
          {{"vehicle_ids", packed.vehicle_ids().size(), sizeof(int32_t)},
           {"futures", packed.futures().size(), kPackedFutureBytes},
           {"neighbour_ids", packed.neighbour_ids().size(), kSlots * sizeof(int32_t)},
           {"fallback", packed.fallback().size(), 1},
           {"slot_masks", packed.slot_masks().size(), sizeof(uint32_t)}});
      !s.ok()) {
    return s;
  }
  const bool flagged = !packed.outside_trained_range().empty();
  if (flagged) {
    if (absl::Status s = CheckPackedArrays(
            "packed_predictions", n,
            {{"outside_trained_range", packed.outside_trained_range().size(), 1}});
        !s.ok()) {
      return s;
    }
  }
  result->mutable_predictions()->Reserve(static_cast<int>(n));
  for (int64_t r = 0; r < n; ++r) {
    v1::VehiclePrediction* p = result->add_predictions();
    p->set_vehicle_id(LoadInt32(packed.vehicle_ids().data() + r * sizeof(int32_t)));
    UnpackFuture(packed.futures().data() + r * kPackedFutureBytes, p->mutable_future());
    AddNeighbourRow(packed.neighbour_ids(), r, p->mutable_neighbour_ids());
    p->set_fallback(packed.fallback()[r] != 0);
    p->set_slot_mask(
        static_cast<uint32_t>(LoadInt32(packed.slot_masks().data() + r * sizeof(uint32_t))));
    *p->mutable_model() = p->fallback() ? packed.fallback_model() : result->model();
    const RangeFlags flags =
        flagged ? static_cast<RangeFlags>(packed.outside_trained_range()[r]) : 0;
    if (flags != 0) {
      p->set_outside_trained_range(true);
      AddPackedRangeExcesses(flags, p->mutable_range_excess());
    }
  }
  result->clear_packed_predictions();
  return absl::OkStatus();
}

absl::Status UnpackIncomplete(v1::FrameResult* result) {
  if (!result->has_packed_incomplete()) return absl::OkStatus();
  const v1::PackedIncomplete& packed = result->packed_incomplete();
  const int64_t n = packed.count();
  if (absl::Status s = CheckPackedArrays(
          "packed_incomplete", n,
          {{"vehicle_ids", packed.vehicle_ids().size(), sizeof(int32_t)},
           {"neighbour_ids", packed.neighbour_ids().size(), kSlots * sizeof(int32_t)},
           {"reason_index", packed.reason_index().size(), sizeof(int32_t)}});
      !s.ok()) {
    return s;
  }
  for (int64_t r = 0; r < n; ++r) {
    const int32_t k = LoadInt32(packed.reason_index().data() + r * sizeof(int32_t));
    if (k < 0 || k >= packed.reasons_size()) {
      return absl::InvalidArgumentError(absl::StrCat("packed_incomplete.reason_index[", r, "] is ",
                                                     k, "; reasons holds ", packed.reasons_size()));
    }
  }
  result->mutable_incomplete()->Reserve(static_cast<int>(n));
  for (int64_t r = 0; r < n; ++r) {
    v1::IncompleteVehicle* v = result->add_incomplete();
    v->set_vehicle_id(LoadInt32(packed.vehicle_ids().data() + r * sizeof(int32_t)));
    v->set_reason(packed.reasons(LoadInt32(packed.reason_index().data() + r * sizeof(int32_t))));
    AddNeighbourRow(packed.neighbour_ids(), r, v->mutable_neighbour_ids());
  }
  result->clear_packed_incomplete();
  return absl::OkStatus();
}

}  // namespace

absl::Status CheckPackedVehicles(const v1::PackedVehicles& packed, absl::string_view field) {
  const int64_t count = packed.count();
  if (count < 0) {
    return absl::InvalidArgumentError(absl::StrCat(field, ": count is ", count, ", negative"));
  }
  const uint64_t ids = static_cast<uint64_t>(count) * 2 * sizeof(int32_t);
  const uint64_t xy = static_cast<uint64_t>(count) * 2 * sizeof(double);
  if (packed.id_lane().size() != ids || packed.xy().size() != xy) {
    return absl::InvalidArgumentError(absl::StrCat(
        field, ": id_lane has ", packed.id_lane().size(), " bytes and xy ", packed.xy().size(),
        ", but count ", count, " needs ", ids, " ([", count, ", 2] little-endian int32) and ", xy,
        " ([", count, ", 2] little-endian float64)"));
  }
  return absl::OkStatus();
}

PackedVehicle PackedVehicleAt(const v1::PackedVehicles& packed, int i) {
  const char* id_lane = packed.id_lane().data() + static_cast<size_t>(i) * 2 * sizeof(int32_t);
  const char* xy = packed.xy().data() + static_cast<size_t>(i) * 2 * sizeof(double);
  return PackedVehicle{LoadInt32(id_lane), LoadInt32(id_lane + sizeof(int32_t)), LoadDouble(xy),
                       LoadDouble(xy + sizeof(double))};
}

void AppendPackedVehicle(const PackedVehicle& vehicle, v1::PackedVehicles* packed) {
  std::string* id_lane = packed->mutable_id_lane();
  std::string* xy = packed->mutable_xy();
  const size_t i = id_lane->size(), j = xy->size();
  id_lane->resize(i + 2 * sizeof(int32_t));
  xy->resize(j + 2 * sizeof(double));
  StoreInt32(vehicle.id, id_lane->data() + i);
  StoreInt32(vehicle.lane, id_lane->data() + i + sizeof(int32_t));
  StoreDouble(vehicle.x, xy->data() + j);
  StoreDouble(vehicle.y, xy->data() + j + sizeof(double));
  packed->set_count(packed->count() + 1);
}

void AppendPackedPrediction(int32_t vehicle_id, const float* future, const EgoOrigin& origin,
                            const int32_t* neighbour_ids, bool fallback, SlotMask slot_mask,
                            RangeFlags range_flags, trajpred::v1::PackedPredictions* packed) {
  std::string* futures = packed->mutable_futures();
  const size_t j = futures->size();
  futures->resize(j + kPackedFutureBytes);
  DecodePackedFuture(future, origin, futures->data() + j);
  AppendInt32s(&vehicle_id, 1, packed->mutable_vehicle_ids());
  AppendInt32s(neighbour_ids, kSlots, packed->mutable_neighbour_ids());
  packed->mutable_fallback()->push_back(fallback ? 1 : 0);
  const int32_t mask = slot_mask;
  AppendInt32s(&mask, 1, packed->mutable_slot_masks());
  packed->mutable_outside_trained_range()->push_back(static_cast<char>(range_flags));
  packed->set_count(packed->count() + 1);
}

absl::Status DecodeFrame(const v1::SceneFrame& frame, int max_vehicles,
                         server::StreamFrameIn* out) {
  out->frame_id = frame.frame_id();
  out->time_us = frame.time_us();
  out->vehicles.clear();
  const bool packed = frame.has_packed_vehicles();
  if (packed && frame.vehicles_size() > 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("frame ", out->frame_id, ": set vehicles or packed_vehicles, not both"));
  }
  if (packed) {
    if (absl::Status s = CheckPackedVehicles(
            frame.packed_vehicles(), absl::StrCat("frame ", out->frame_id, ": packed_vehicles"));
        !s.ok()) {
      return s;
    }
  }
  const int n = packed ? frame.packed_vehicles().count() : frame.vehicles_size();
  if (absl::Status s = server::CheckVehicleCount(out->frame_id, n, max_vehicles); !s.ok()) {
    return s;
  }
  out->vehicles.reserve(n);
  if (packed) {
    for (int i = 0; i < n; ++i) {
      const PackedVehicle v = PackedVehicleAt(frame.packed_vehicles(), i);
      out->vehicles.push_back({v.id, v.lane, v.x, v.y});
    }
  } else {
    for (const v1::VehicleObservation& v : frame.vehicles()) {
      out->vehicles.push_back({v.id(), v.lane(), v.x(), v.y()});
    }
  }
  return absl::OkStatus();
}

RangeCounts AddFrameAnswers(const FrameAnswers& answers, ResultForm form, v1::FrameResult* result) {
  const server::StreamBatch& batch = *answers.batch;
  const std::vector<server::StreamVehicleScene>& vehicles = batch.vehicles;
  // Each vehicle's row in the model's or the fallback's futures, or -1.
  std::vector<int> main_of(vehicles.size(), -1);
  std::vector<int> fallback_of(vehicles.size(), -1);
  for (size_t k = 0; k < batch.scene_of.size(); ++k) main_of[batch.scene_of[k]] = k;
  if (!answers.fallback_futures.empty()) {
    for (size_t k = 0; k < batch.ego_scene_of.size(); ++k) fallback_of[batch.ego_scene_of[k]] = k;
  }
  v1::PackedPredictions* packed =
      form.packed_predictions ? result->mutable_packed_predictions() : nullptr;
  if (packed) {
    packed->mutable_vehicle_ids()->reserve(vehicles.size() * sizeof(int32_t));
    packed->mutable_futures()->reserve(vehicles.size() * kPackedFutureBytes);
    packed->mutable_neighbour_ids()->reserve(vehicles.size() * kSlots * sizeof(int32_t));
    packed->mutable_fallback()->reserve(vehicles.size());
    packed->mutable_slot_masks()->reserve(vehicles.size() * sizeof(uint32_t));
    packed->mutable_outside_trained_range()->reserve(vehicles.size());
  }
  RangeCounts counts;
  std::optional<PackedIncompleteWriter> packed_incomplete;
  if (form.packed_incomplete) packed_incomplete.emplace(result->mutable_packed_incomplete());
  for (size_t i = 0; i < vehicles.size(); ++i) {
    const server::StreamVehicleScene& v = vehicles[i];
    if (!v.model_scene && packed_incomplete) {
      packed_incomplete->Append(v.vehicle_id, v.neighbour_ids.data(), v.reason);
    } else if (!v.model_scene) {
      v1::IncompleteVehicle* inc = result->add_incomplete();
      inc->set_vehicle_id(v.vehicle_id);
      inc->set_reason(v.reason);
      for (int32_t id : v.neighbour_ids) inc->add_neighbour_ids(id);
    }
    const float* future = nullptr;
    const v1::ModelRef* model = nullptr;
    // The vehicle's scene as its model read it, and that model's range.
    const std::vector<float>* scenes = nullptr;
    int row = 0;
    const TrainedRange* range = nullptr;
    if (main_of[i] >= 0) {
      row = main_of[i];
      future = answers.futures.data() + static_cast<size_t>(row) * kFutureFloats;
      model = answers.model;
      scenes = &batch.scenes;
      range = answers.range;
    } else if (fallback_of[i] >= 0) {
      row = fallback_of[i];
      future = answers.fallback_futures.data() + static_cast<size_t>(row) * kFutureFloats;
      model = answers.fallback_model;
      scenes = &batch.ego_scenes;
      range = answers.fallback_range;
    } else {
      continue;
    }
    const float* scene =
        range == nullptr ? nullptr : scenes->data() + static_cast<size_t>(row) * kSceneFloats;
    const RangeFlags range_flags = RangeFlagsOf(range, scene);
    if (range_flags != 0) ++(main_of[i] >= 0 ? counts.model : counts.fallback);
    const EgoOrigin origin{v.origin_x, v.origin_y};
    const bool fallback = !v.model_scene;
    // A fallback reads the ego alone.
    const SlotMask slot_mask = fallback ? SlotBit(kEgoSlot) : v.slot_mask;
    if (packed) {
      AppendPackedPrediction(v.vehicle_id, future, origin, v.neighbour_ids.data(), fallback,
                             slot_mask, range_flags, packed);
      if (fallback && !packed->has_fallback_model()) *packed->mutable_fallback_model() = *model;
      continue;
    }
    v1::VehiclePrediction* p = result->add_predictions();
    p->set_vehicle_id(v.vehicle_id);
    DecodeFuture(future, origin, p->mutable_future());
    for (int32_t id : v.neighbour_ids) p->add_neighbour_ids(id);
    *p->mutable_model() = *model;
    p->set_fallback(fallback);
    p->set_slot_mask(slot_mask);
    if (range_flags != 0) {
      p->set_outside_trained_range(true);
      AddRangeExcesses(*range, scene, range_flags, p->mutable_range_excess());
    }
  }
  return counts;
}

void ClearFrameAnswers(v1::FrameResult* result) {
  result->clear_predictions();
  result->clear_incomplete();
  result->clear_packed_predictions();
  result->clear_packed_incomplete();
}

int64_t PackedFrameResultBytes(int64_t vehicles, size_t model_name_bytes) {
  // The rest at its largest (64 skipped ids, every int64 negative, 300-byte names) measured 893
  // bytes besides the names, in tests/codec/stream_codec_test.cc.
  constexpr int64_t kRest = 1024;
  return vehicles * kPackedPredictionRowBytes + kRest + 2 * static_cast<int64_t>(model_name_bytes);
}

void SetFrameError(const absl::Status& status, v1::FrameResult* result) {
  result->mutable_error()->set_code(static_cast<int>(status.code()));
  result->mutable_error()->set_message(std::string(status.message()));
}

void PackedIncompleteWriter::Append(int32_t vehicle_id, const int32_t* neighbour_ids,
                                    absl::string_view reason) {
  int32_t reason_index;
  if (auto it = index_of_.find(reason); it != index_of_.end()) {
    reason_index = it->second;
  } else {
    reason_index = out_->reasons_size();
    std::string* stored = out_->add_reasons();
    stored->assign(reason.data(), reason.size());
    index_of_.emplace(*stored, reason_index);  // keyed on the stored text, which stays put
  }
  AppendInt32s(&vehicle_id, 1, out_->mutable_vehicle_ids());
  AppendInt32s(neighbour_ids, kSlots, out_->mutable_neighbour_ids());
  AppendInt32s(&reason_index, 1, out_->mutable_reason_index());
  out_->set_count(out_->count() + 1);
}

absl::Status UnpackFrameResult(v1::FrameResult* result) {
  if (absl::Status s = UnpackPredictions(result); !s.ok()) return s;
  return UnpackIncomplete(result);
}

}  // namespace trajpred::api
