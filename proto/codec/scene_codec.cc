#include "proto/codec/scene_codec.h"

#include <cmath>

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

}  // namespace

std::optional<SceneProblem> EncodeScene(const trajpred::v1::Scene& scene, absl::string_view label,
                                        float* out, EgoOrigin* origin) {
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
  const trajpred::v1::Point& now = scene.tracks(kEgoSlot).points(kHistoryPoints - 1);
  // The ego's own current point must be sane before anything is measured from it.
  if (!std::isfinite(now.x()) || !std::isfinite(now.y()) ||
      std::fabs(now.x()) > kMaxAbsCoordinateMetres ||
      std::fabs(now.y()) > kMaxAbsCoordinateMetres) {
    const bool x_bad = !std::isfinite(now.x()) || std::fabs(now.x()) > kMaxAbsCoordinateMetres;
    if (auto p = CheckCoordinate(label, kEgoSlot, kHistoryPoints - 1, x_bad ? "x" : "y",
                                 x_bad ? now.x() : now.y(), x_bad ? now.x() : now.y())) {
      return p;
    }
  }
  const EgoOrigin ego{now.x(), now.y()};
  constexpr double kFeetPerMetre = 1.0 / kMetresPerFoot;
  // Every point is checked before any is written: a refused scene leaves `out` as it was.
  for (int slot = 0; slot < kSlots; ++slot) {
    for (int t = 0; t < kHistoryPoints; ++t) {
      const trajpred::v1::Point& p = scene.tracks(slot).points(t);
      if (auto bad = CheckCoordinate(label, slot, t, "x", p.x(), ego.x)) return bad;
      if (auto bad = CheckCoordinate(label, slot, t, "y", p.y(), ego.y)) return bad;
    }
  }
  for (int slot = 0; slot < kSlots; ++slot) {
    for (int t = 0; t < kHistoryPoints; ++t) {
      const trajpred::v1::Point& p = scene.tracks(slot).points(t);
      out[SceneIndex(slot, t, 0)] = static_cast<float>((p.x() - ego.x) * kFeetPerMetre);
      out[SceneIndex(slot, t, 1)] = static_cast<float>((p.y() - ego.y) * kFeetPerMetre);
    }
  }
  *origin = ego;
  return std::nullopt;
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

}  // namespace trajpred::api
