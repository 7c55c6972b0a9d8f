#include "model/core/trained_range.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "model/core/scene_layout.h"

namespace trajpred {
namespace {

// One second of history is this many 0.2 s steps.
constexpr int kSecondSteps = 5;
constexpr double kSecond = kSecondSteps * kHistoryStepSeconds;
constexpr int kLast = kHistoryPoints - 1;

double EgoAt(const float* scene, int point, int coord) {
  return scene[SceneIndex(kEgoSlot, point, coord)] * kMetresPerFoot;
}

// The linearly interpolated quantile q of sorted `v` (not empty).
double Quantile(const std::vector<double>& v, double q) {
  const double at = q * static_cast<double>(v.size() - 1);
  const size_t i = static_cast<size_t>(std::floor(at));
  if (i + 1 >= v.size()) return v.back();
  return v[i] + (at - static_cast<double>(i)) * (v[i + 1] - v[i]);
}

}  // namespace

absl::string_view RangeQuantityName(RangeQuantity q) {
  switch (q) {
    case RangeQuantity::kEgoSpeed:
      return "ego_speed_mps";
    case RangeQuantity::kEgoAcceleration:
      return "ego_acceleration_mps2";
    case RangeQuantity::kEgoLateralSpeed:
      return "ego_lateral_speed_mps";
  }
  return "unknown";
}

std::array<double, kRangeQuantities> EgoMotionOf(const float* scene) {
  const double last_speed =
      (EgoAt(scene, kLast, 1) - EgoAt(scene, kLast - kSecondSteps, 1)) / kSecond;
  const double first_speed = (EgoAt(scene, kSecondSteps, 1) - EgoAt(scene, 0, 1)) / kSecond;
  // The two mean speeds belong to the middles of the first and the last second.
  const double between = (kLast - kSecondSteps) * kHistoryStepSeconds;
  const double lateral = (EgoAt(scene, kLast, 0) - EgoAt(scene, kLast - kSecondSteps, 0)) / kSecond;
  return {last_speed, (last_speed - first_speed) / between, lateral};
}

std::optional<TrainedRange> MeasureTrainedRange(const float* scenes,
                                                absl::Span<const size_t> indices) {
  if (indices.empty()) return std::nullopt;
  std::array<std::vector<double>, kRangeQuantities> values;
  for (std::vector<double>& v : values) v.reserve(indices.size());
  for (size_t i : indices) {
    const std::array<double, kRangeQuantities> m = EgoMotionOf(scenes + i * kSceneFloats);
    for (int q = 0; q < kRangeQuantities; ++q) values[q].push_back(m[q]);
  }
  TrainedRange range;
  range.pieces = static_cast<int64_t>(indices.size());
  for (int q = 0; q < kRangeQuantities; ++q) {
    std::sort(values[q].begin(), values[q].end());
    range.low[q] = Quantile(values[q], kTrainedRangeLowQuantile);
    range.high[q] = Quantile(values[q], kTrainedRangeHighQuantile);
  }
  return range;
}

std::string TrainedRangeJson(const TrainedRange& range) {
  nlohmann::ordered_json json;
  json["quantiles"] = {kTrainedRangeLowQuantile, kTrainedRangeHighQuantile};
  json["pieces"] = range.pieces;
  for (int q = 0; q < kRangeQuantities; ++q) {
    // Rounded outwards, so that every measured piece stays inside the recorded range.
    json[std::string(RangeQuantityName(static_cast<RangeQuantity>(q)))] = {
        std::floor(range.low[q] * 1e3) / 1e3, std::ceil(range.high[q] * 1e3) / 1e3};
  }
  return json.dump();
}

absl::StatusOr<std::optional<TrainedRange>> TrainedRangeOf(
    const std::map<std::string, std::string>& metadata) {
  auto it = metadata.find(kTrainedRangeKey);
  if (it == metadata.end()) return std::nullopt;
  auto bad = [](absl::string_view why) {
    return absl::InvalidArgumentError(absl::StrCat(kTrainedRangeKey, ": ", why));
  };
  const nlohmann::json json = nlohmann::json::parse(it->second, nullptr, false);
  if (json.is_discarded() || !json.is_object()) return bad("not a JSON object");
  TrainedRange range;
  if (auto p = json.find("pieces"); p != json.end() && p->is_number_integer()) {
    range.pieces = p->get<int64_t>();
  }
  for (int q = 0; q < kRangeQuantities; ++q) {
    const std::string name(RangeQuantityName(static_cast<RangeQuantity>(q)));
    auto v = json.find(name);
    if (v == json.end()) return bad(absl::StrCat("has no ", name));
    if (!v->is_array() || v->size() != 2 || !(*v)[0].is_number() || !(*v)[1].is_number()) {
      return bad(absl::StrCat(name, " is not a [low, high] pair of numbers"));
    }
    range.low[q] = (*v)[0].get<double>();
    range.high[q] = (*v)[1].get<double>();
    if (!std::isfinite(range.low[q]) || !std::isfinite(range.high[q]) ||
        range.low[q] > range.high[q]) {
      return bad(absl::StrCat(name, " is not a finite range with low <= high"));
    }
  }
  return range;
}

RangeFlags CheckTrainedRange(const TrainedRange& range, const float* scene) {
  const std::array<double, kRangeQuantities> m = EgoMotionOf(scene);
  RangeFlags flags = 0;
  for (int q = 0; q < kRangeQuantities; ++q) {
    if (m[q] < range.low[q] || m[q] > range.high[q]) flags |= 1u << q;
  }
  return flags;
}

std::vector<RangeExcess> RangeExcesses(const TrainedRange& range, const float* scene,
                                       RangeFlags flags) {
  const std::array<double, kRangeQuantities> m = EgoMotionOf(scene);
  std::vector<RangeExcess> out;
  for (int q = 0; q < kRangeQuantities; ++q) {
    if ((flags & (1u << q)) == 0) continue;
    out.push_back({static_cast<RangeQuantity>(q), m[q], range.low[q], range.high[q]});
  }
  return out;
}

std::string DescribeExcess(const RangeExcess& excess) {
  return absl::StrFormat("%s %.2f is outside the trained range [%.2f, %.2f]",
                         RangeQuantityName(excess.quantity), excess.value, excess.low, excess.high);
}

}  // namespace trajpred
