#include "proto/codec/scene_codec.h"

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <initializer_list>
#include <string>

#include "absl/strings/str_cat.h"
#include "model/core/scene_layout.h"

namespace trajpred::api {
namespace {

std::string SlotLabel(int slot) {
  return absl::StrCat("slot ", slot + 1, " (", SlotName(slot), ")");
}

std::optional<SceneProblem> CheckCoordinate(absl::string_view label, int slot, int point,
                                            const char* axis, double value, double ego) {
  auto problem = [&](absl::string_view what) {
    return SceneProblem{
        slot + 1, point,
        absl::StrCat(label, " ", SlotLabel(slot), " point ", point, ": ", axis, " ", what)};
  };
  if (std::isnan(value)) return problem("is NaN");
  if (std::isinf(value)) return problem("is infinite");
  if (std::fabs(value) > kMaxAbsCoordinateMetres) {
    return problem(absl::StrCat("= ", value, " m is beyond ", kMaxAbsCoordinateMetres,
                                " m from the frame's origin"));
  }
  if (std::fabs(value - ego) > kMaxDistanceFromEgoMetres) {
    return problem(absl::StrCat("= ", value, " m is ", std::fabs(value - ego),
                                " m from the ego's current position (at most ",
                                kMaxDistanceFromEgoMetres, " m; mixed frames or units?)"));
  }
  return std::nullopt;
}

// The packed form is little-endian whatever the host; on a little-endian one it is a copy.
double LoadDouble(const char* p) {
  uint64_t bits = 0;
  if constexpr (std::endian::native == std::endian::little) {
    std::memcpy(&bits, p, sizeof bits);
  } else {
    for (int i = 7; i >= 0; --i) bits = (bits << 8) | static_cast<unsigned char>(p[i]);
  }
  return std::bit_cast<double>(bits);
}

void StoreDouble(double value, char* p) {
  uint64_t bits = std::bit_cast<uint64_t>(value);
  if constexpr (std::endian::native == std::endian::little) {
    std::memcpy(p, &bits, sizeof bits);
  } else {
    for (int i = 0; i < 8; ++i, bits >>= 8) p[i] = static_cast<char>(bits & 0xff);
  }
}

int32_t LoadInt32(const char* p) {
  uint32_t bits = 0;
  for (int i = 3; i >= 0; --i) bits = (bits << 8) | static_cast<unsigned char>(p[i]);
  return static_cast<int32_t>(bits);
}

void StoreInt32(int32_t value, char* p) {
  uint32_t bits = static_cast<uint32_t>(value);
  for (int i = 0; i < 4; ++i, bits >>= 8) p[i] = static_cast<char>(bits & 0xff);
}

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

struct XY {
  double x;
  double y;
};

// Checks and converts a scene of the right shape whose point (slot, t) is `point(slot, t)`: the
// one implementation behind both wire forms, so they refuse and round alike.
template <typename PointFn>
std::optional<SceneProblem> EncodePoints(PointFn point, absl::string_view label, float* out,
                                         EgoOrigin* origin) {
  const XY now = point(kEgoSlot, kHistoryPoints - 1);
  // The ego's own current point must be sane before anything is measured from it.
  if (!std::isfinite(now.x) || !std::isfinite(now.y) ||
      std::fabs(now.x) > kMaxAbsCoordinateMetres || std::fabs(now.y) > kMaxAbsCoordinateMetres) {
    const bool x_bad = !std::isfinite(now.x) || std::fabs(now.x) > kMaxAbsCoordinateMetres;
    if (auto p = CheckCoordinate(label, kEgoSlot, kHistoryPoints - 1, x_bad ? "x" : "y",
                                 x_bad ? now.x : now.y, x_bad ? now.x : now.y)) {
      return p;
    }
  }
  const EgoOrigin ego{now.x, now.y};
  constexpr double kFeetPerMetre = 1.0 / kMetresPerFoot;
  // Every point is checked before any is written: a refused scene leaves `out` as it was. The
  // comparisons are false for NaN, so a value that passes them is one CheckCoordinate accepts;
  // only a failing one pays for finding out why.
  auto ok = [](double v, double ego) {
    return std::fabs(v) <= kMaxAbsCoordinateMetres &&
           std::fabs(v - ego) <= kMaxDistanceFromEgoMetres;
  };
  for (int slot = 0; slot < kSlots; ++slot) {
    for (int t = 0; t < kHistoryPoints; ++t) {
      const XY p = point(slot, t);
      if (ok(p.x, ego.x) && ok(p.y, ego.y)) continue;
      if (auto bad = CheckCoordinate(label, slot, t, "x", p.x, ego.x)) return bad;
      if (auto bad = CheckCoordinate(label, slot, t, "y", p.y, ego.y)) return bad;
    }
  }
  for (int slot = 0; slot < kSlots; ++slot) {
    for (int t = 0; t < kHistoryPoints; ++t) {
      const XY p = point(slot, t);
      out[SceneIndex(slot, t, 0)] = static_cast<float>((p.x - ego.x) * kFeetPerMetre);
      out[SceneIndex(slot, t, 1)] = static_cast<float>((p.y - ego.y) * kFeetPerMetre);
    }
  }
  *origin = ego;
  return std::nullopt;
}

// The wrong track or point count of a typed scene, which the packed form cannot have.
std::optional<SceneProblem> CheckShape(const trajpred::v1::Scene& scene, absl::string_view label) {
  if (scene.tracks_size() != kSlots) {
    return SceneProblem{
        0, -1,
        absl::StrCat(label, " has ", scene.tracks_size(),
                     " tracks, expected 9 (slots 1-9 in the order of docs/MODEL.md)")};
  }
  for (int slot = 0; slot < kSlots; ++slot) {
    const int n = scene.tracks(slot).points_size();
    if (n != kHistoryPoints) {
      return SceneProblem{slot + 1, -1,
                          absl::StrCat(label, " ", SlotLabel(slot), " has ", n,
                                       " points, expected 16 (3 s at 0.2 s, oldest first)")};
    }
  }
  return std::nullopt;
}

}  // namespace

std::optional<SceneProblem> EncodeScene(const trajpred::v1::Scene& scene, absl::string_view label,
                                        float* out, EgoOrigin* origin) {
  if (auto bad = CheckShape(scene, label)) return bad;
  return EncodePoints(
      [&scene](int slot, int t) {
        const trajpred::v1::Point& p = scene.tracks(slot).points(t);
        return XY{p.x(), p.y()};
      },
      label, out, origin);
}

absl::Status CheckPackedScenes(const trajpred::v1::PackedScenes& packed, absl::string_view field,
                               std::optional<int> expected_count) {
  const int64_t count = packed.count();
  if (expected_count.has_value() && count != *expected_count) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, ": count is ", count, ", expected ", *expected_count));
  }
  if (count < 0) {
    return absl::InvalidArgumentError(absl::StrCat(field, ": count is ", count, ", negative"));
  }
  const uint64_t want = static_cast<uint64_t>(count) * kPackedSceneBytes;
  if (packed.xy().size() != want) {
    return absl::InvalidArgumentError(absl::StrCat(
        field, ": xy has ", packed.xy().size(), " bytes, but count ", count, " needs ", want, " ([",
        count, ", 9, 16, 2] little-endian float64, ", kPackedSceneBytes, " bytes a scene)"));
  }
  return absl::OkStatus();
}

std::optional<SceneProblem> EncodePackedScene(const char* xy, absl::string_view label, float* out,
                                              EgoOrigin* origin) {
  return EncodePoints(
      [xy](int slot, int t) {
        const char* p = xy + ((slot * kHistoryPoints + t) * 2) * sizeof(double);
        return XY{LoadDouble(p), LoadDouble(p + sizeof(double))};
      },
      label, out, origin);
}

absl::Status AppendPackedScene(const trajpred::v1::Scene& scene, std::string* xy) {
  if (auto bad = CheckShape(scene, "scene")) return absl::InvalidArgumentError(bad->message);
  const size_t at = xy->size();
  xy->resize(at + kPackedSceneBytes);
  char* p = xy->data() + at;
  for (const trajpred::v1::Track& track : scene.tracks()) {
    for (const trajpred::v1::Point& point : track.points()) {
      StoreDouble(point.x(), p);
      StoreDouble(point.y(), p + sizeof(double));
      p += 2 * sizeof(double);
    }
  }
  return absl::OkStatus();
}

void DecodeFuture(const float* future, const EgoOrigin& origin, trajpred::v1::Trajectory* out) {
  out->clear_points();
  out->mutable_points()->Reserve(kFuturePoints);
  for (int t = 0; t < kFuturePoints; ++t) {
    trajpred::v1::Point* p = out->add_points();
    p->set_x(origin.x + static_cast<double>(future[FutureIndex(t, 0)]) * kMetresPerFoot);
    p->set_y(origin.y + static_cast<double>(future[FutureIndex(t, 1)]) * kMetresPerFoot);
  }
}

absl::Status CheckPackedVehicles(const trajpred::v1::PackedVehicles& packed,
                                 absl::string_view field) {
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

PackedVehicle PackedVehicleAt(const trajpred::v1::PackedVehicles& packed, int i) {
  const char* id_lane = packed.id_lane().data() + static_cast<size_t>(i) * 2 * sizeof(int32_t);
  const char* xy = packed.xy().data() + static_cast<size_t>(i) * 2 * sizeof(double);
  return PackedVehicle{LoadInt32(id_lane), LoadInt32(id_lane + sizeof(int32_t)), LoadDouble(xy),
                       LoadDouble(xy + sizeof(double))};
}

void AppendPackedVehicle(const PackedVehicle& vehicle, trajpred::v1::PackedVehicles* packed) {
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

void DecodePackedFuture(const float* future, const EgoOrigin& origin, char* xy) {
  for (int t = 0; t < kFuturePoints; ++t) {
    char* p = xy + t * 2 * sizeof(double);
    StoreDouble(origin.x + static_cast<double>(future[FutureIndex(t, 0)]) * kMetresPerFoot, p);
    StoreDouble(origin.y + static_cast<double>(future[FutureIndex(t, 1)]) * kMetresPerFoot,
                p + sizeof(double));
  }
}

void UnpackFuture(const char* xy, trajpred::v1::Trajectory* out) {
  out->clear_points();
  out->mutable_points()->Reserve(kFuturePoints);
  for (int t = 0; t < kFuturePoints; ++t) {
    trajpred::v1::Point* p = out->add_points();
    p->set_x(LoadDouble(xy + t * 2 * sizeof(double)));
    p->set_y(LoadDouble(xy + (t * 2 + 1) * sizeof(double)));
  }
}

void AppendPackedPrediction(int32_t vehicle_id, const float* future, const EgoOrigin& origin,
                            const int32_t* neighbour_ids, bool fallback,
                            trajpred::v1::PackedPredictions* packed) {
  std::string* futures = packed->mutable_futures();
  const size_t j = futures->size();
  futures->resize(j + kPackedFutureBytes);
  DecodePackedFuture(future, origin, futures->data() + j);
  AppendInt32s(&vehicle_id, 1, packed->mutable_vehicle_ids());
  AppendInt32s(neighbour_ids, kSlots, packed->mutable_neighbour_ids());
  packed->mutable_fallback()->push_back(fallback ? 1 : 0);
  packed->set_count(packed->count() + 1);
}

namespace {

absl::Status UnpackPredictions(trajpred::v1::FrameResult* result) {
  if (!result->has_packed_predictions()) return absl::OkStatus();
  const trajpred::v1::PackedPredictions& packed = result->packed_predictions();
  const int64_t n = packed.count();
  if (absl::Status s = CheckPackedArrays(
          "packed_predictions", n,
          {{"vehicle_ids", packed.vehicle_ids().size(), sizeof(int32_t)},
           {"futures", packed.futures().size(), kPackedFutureBytes},
           {"neighbour_ids", packed.neighbour_ids().size(), kSlots * sizeof(int32_t)},
           {"fallback", packed.fallback().size(), 1}});
      !s.ok()) {
    return s;
  }
  result->mutable_predictions()->Reserve(static_cast<int>(n));
  for (int64_t r = 0; r < n; ++r) {
    trajpred::v1::VehiclePrediction* p = result->add_predictions();
    p->set_vehicle_id(LoadInt32(packed.vehicle_ids().data() + r * sizeof(int32_t)));
    UnpackFuture(packed.futures().data() + r * kPackedFutureBytes, p->mutable_future());
    AddNeighbourRow(packed.neighbour_ids(), r, p->mutable_neighbour_ids());
    p->set_fallback(packed.fallback()[r] != 0);
    *p->mutable_model() = p->fallback() ? packed.fallback_model() : result->model();
  }
  result->clear_packed_predictions();
  return absl::OkStatus();
}

absl::Status UnpackIncomplete(trajpred::v1::FrameResult* result) {
  if (!result->has_packed_incomplete()) return absl::OkStatus();
  const trajpred::v1::PackedIncomplete& packed = result->packed_incomplete();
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
    trajpred::v1::IncompleteVehicle* v = result->add_incomplete();
    v->set_vehicle_id(LoadInt32(packed.vehicle_ids().data() + r * sizeof(int32_t)));
    v->set_reason(packed.reasons(LoadInt32(packed.reason_index().data() + r * sizeof(int32_t))));
    AddNeighbourRow(packed.neighbour_ids(), r, v->mutable_neighbour_ids());
  }
  result->clear_packed_incomplete();
  return absl::OkStatus();
}

}  // namespace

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

absl::Status UnpackFrameResult(trajpred::v1::FrameResult* result) {
  if (absl::Status s = UnpackPredictions(result); !s.ok()) return s;
  return UnpackIncomplete(result);
}

}  // namespace trajpred::api
