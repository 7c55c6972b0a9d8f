#include "proto/codec/scene_codec.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>

#include "absl/strings/str_cat.h"
#include "model/core/scene_layout.h"
#include "proto/codec/little_endian.h"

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

struct XY {
  double x;
  double y;
};

// Checks and converts a scene of the right shape whose point (slot, t) is `point(slot, t)` for
// each slot of `present` (which holds the ego), the others written as zero and never read: the
// one implementation behind both wire forms, so they refuse and round alike.
template <typename PointFn>
std::optional<SceneProblem> EncodePoints(PointFn point, SlotMask present, absl::string_view label,
                                         float* out, EgoOrigin* origin) {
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
    if (!SlotPresent(present, slot)) continue;
    for (int t = 0; t < kHistoryPoints; ++t) {
      const XY p = point(slot, t);
      if (ok(p.x, ego.x) && ok(p.y, ego.y)) continue;
      if (auto bad = CheckCoordinate(label, slot, t, "x", p.x, ego.x)) return bad;
      if (auto bad = CheckCoordinate(label, slot, t, "y", p.y, ego.y)) return bad;
    }
  }
  for (int slot = 0; slot < kSlots; ++slot) {
    if (!SlotPresent(present, slot)) {
      std::fill(out + SceneIndex(slot, 0, 0), out + SceneIndex(slot + 1, 0, 0), 0.0f);
      continue;
    }
    for (int t = 0; t < kHistoryPoints; ++t) {
      const XY p = point(slot, t);
      out[SceneIndex(slot, t, 0)] = static_cast<float>((p.x - ego.x) * kFeetPerMetre);
      out[SceneIndex(slot, t, 1)] = static_cast<float>((p.y - ego.y) * kFeetPerMetre);
    }
  }
  *origin = ego;
  return std::nullopt;
}

// The wrong track or point count of a typed scene, which the packed form cannot have. With
// `present`, a track without points is an empty slot (not the ego's) and *present says which
// slots hold one; without, every track must have its 16 points.
std::optional<SceneProblem> CheckShape(const trajpred::v1::Scene& scene, absl::string_view label,
                                       SlotMask* present) {
  if (scene.tracks_size() != kSlots) {
    return SceneProblem{
        0, -1,
        absl::StrCat(label, " has ", scene.tracks_size(),
                     " tracks, expected 9 (slots 1-9 in the order of docs/MODEL.md)")};
  }
  SlotMask mask = 0;
  for (int slot = 0; slot < kSlots; ++slot) {
    const int n = scene.tracks(slot).points_size();
    if (n == 0 && present != nullptr && slot == kEgoSlot) {
      return SceneProblem{
          slot + 1, -1,
          absl::StrCat(label, " ", SlotLabel(slot), " has no points: the ego slot is never empty")};
    }
    if (n == 0 && present != nullptr) continue;
    if (n != kHistoryPoints) {
      return SceneProblem{slot + 1, -1,
                          absl::StrCat(label, " ", SlotLabel(slot), " has ", n,
                                       " points, expected 16 (3 s at 0.2 s, oldest first)",
                                       present != nullptr ? ", or none for an empty slot" : "")};
    }
    mask |= SlotBit(slot);
  }
  if (present != nullptr) *present = mask;
  return std::nullopt;
}

// A wire slot mask that Predictor::Predict would refuse, named as EncodeScene names slots.
std::optional<SceneProblem> CheckWireSlotMask(uint32_t mask, absl::string_view label) {
  if ((mask & ~static_cast<uint32_t>(kAllSlots)) != 0) {
    return SceneProblem{0, -1,
                        absl::StrCat(label, " slot mask 0x", absl::Hex(mask),
                                     " has bits beyond slot 9 (bit s is 0-based slot s, 0x1ff "
                                     "every slot)")};
  }
  if (!SlotPresent(static_cast<SlotMask>(mask), kEgoSlot)) {
    return SceneProblem{kEgoSlot + 1, -1,
                        absl::StrCat(label, " ", SlotLabel(kEgoSlot), " is empty in slot mask 0x",
                                     absl::Hex(mask), ": the ego slot is never empty")};
  }
  return std::nullopt;
}

}  // namespace

std::optional<SceneProblem> EncodeScene(const trajpred::v1::Scene& scene, absl::string_view label,
                                        float* out, EgoOrigin* origin, SlotMask* mask) {
  SlotMask present = kAllSlots;
  if (auto bad = CheckShape(scene, label, mask != nullptr ? &present : nullptr)) return bad;
  std::optional<SceneProblem> problem = EncodePoints(
      [&scene](int slot, int t) {
        const trajpred::v1::Point& p = scene.tracks(slot).points(t);
        return XY{p.x(), p.y()};
      },
      present, label, out, origin);
  if (!problem && mask != nullptr) *mask = present;
  return problem;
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
  const uint64_t masks = static_cast<uint64_t>(count) * kPackedSlotMaskBytes;
  if (!packed.slot_masks().empty() && packed.slot_masks().size() != masks) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, ": slot_masks has ", packed.slot_masks().size(), " bytes, but count ",
                     count, " needs ", masks, " ([", count,
                     "] little-endian uint32), or none when every slot is present"));
  }
  return absl::OkStatus();
}

uint32_t PackedSlotMask(const trajpred::v1::PackedScenes& packed, int i) {
  if (packed.slot_masks().empty()) return kAllSlots;
  return static_cast<uint32_t>(
      LoadInt32(packed.slot_masks().data() + static_cast<size_t>(i) * kPackedSlotMaskBytes));
}

std::optional<SceneProblem> EncodePackedScene(const char* xy, absl::string_view label, float* out,
                                              EgoOrigin* origin, uint32_t slot_mask) {
  if (auto bad = CheckWireSlotMask(slot_mask, label)) return bad;
  return EncodePoints(
      [xy](int slot, int t) {
        const char* p = xy + ((slot * kHistoryPoints + t) * 2) * sizeof(double);
        return XY{LoadDouble(p), LoadDouble(p + sizeof(double))};
      },
      static_cast<SlotMask>(slot_mask), label, out, origin);
}

absl::Status AppendPackedScene(const trajpred::v1::Scene& scene, std::string* xy,
                               std::string* slot_masks) {
  SlotMask present = kAllSlots;
  if (auto bad = CheckShape(scene, "scene", slot_masks != nullptr ? &present : nullptr)) {
    return absl::InvalidArgumentError(bad->message);
  }
  const size_t at = xy->size();
  xy->resize(at + kPackedSceneBytes, '\0');  // an empty slot's values: zero, never read
  for (int slot = 0; slot < kSlots; ++slot) {
    if (!SlotPresent(present, slot)) continue;
    char* p = xy->data() + at + SceneIndex(slot, 0, 0) * sizeof(double);
    for (const trajpred::v1::Point& point : scene.tracks(slot).points()) {
      StoreDouble(point.x(), p);
      StoreDouble(point.y(), p + sizeof(double));
      p += 2 * sizeof(double);
    }
  }
  if (slot_masks != nullptr) {
    const size_t m = slot_masks->size();
    slot_masks->resize(m + kPackedSlotMaskBytes);
    StoreInt32(present, slot_masks->data() + m);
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

RangeFlags RangeFlagsOf(const TrainedRange* range, const float* scene) {
  return range == nullptr ? 0 : CheckTrainedRange(*range, scene);
}

void AddRangeExcesses(const TrainedRange& range, const float* scene, RangeFlags flags,
                      google::protobuf::RepeatedPtrField<v1::RangeExcess>* out) {
  for (const RangeExcess& e : RangeExcesses(range, scene, flags)) {
    v1::RangeExcess* m = out->Add();
    m->set_quantity(std::string(RangeQuantityName(e.quantity)));
    m->set_value(e.value);
    m->set_trained_low(e.low);
    m->set_trained_high(e.high);
  }
}

void AddPackedRangeExcesses(RangeFlags flags,
                            google::protobuf::RepeatedPtrField<v1::RangeExcess>* out) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (int q = 0; q < kRangeQuantities; ++q) {
    if ((flags & (1u << q)) == 0) continue;
    v1::RangeExcess* m = out->Add();
    m->set_quantity(std::string(RangeQuantityName(static_cast<RangeQuantity>(q))));
    m->set_value(nan);
    m->set_trained_low(nan);
    m->set_trained_high(nan);
  }
}

}  // namespace trajpred::api
