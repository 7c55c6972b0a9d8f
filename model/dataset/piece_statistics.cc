#include "model/dataset/piece_statistics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <set>
#include <tuple>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "model/core/scene_layout.h"

namespace trajpred {
namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();

// One side of "LO-HI": empty for unbounded, else a finite number.
bool ParseBound(absl::string_view text, double unbounded, double* value) {
  if (text.empty()) {
    *value = unbounded;
    return true;
  }
  return absl::SimpleAtod(text, value) && std::isfinite(*value);
}

}  // namespace

double EgoSpeedMs(const float* scene) {
  const int last = kHistoryPoints - 1;
  const double dx = static_cast<double>(scene[SceneIndex(kEgoSlot, last, 0)]) -
                    scene[SceneIndex(kEgoSlot, last - 1, 0)];
  const double dy = static_cast<double>(scene[SceneIndex(kEgoSlot, last, 1)]) -
                    scene[SceneIndex(kEgoSlot, last - 1, 1)];
  return std::hypot(dx, dy) * kMetresPerFoot / kHistoryStepSeconds;
}

double EgoLateralMotionFt(const float* scene) {
  return std::abs(static_cast<double>(scene[SceneIndex(kEgoSlot, kHistoryPoints - 1, 0)]) -
                  scene[SceneIndex(kEgoSlot, 0, 0)]);
}

absl::StatusOr<SpeedBand> ParseSpeedBand(absl::string_view text) {
  const std::vector<absl::string_view> sides = absl::StrSplit(text, '-');
  SpeedBand band{-kInfinity, kInfinity};
  if (sides.size() != 2 || !ParseBound(sides[0], -kInfinity, &band.low) ||
      !ParseBound(sides[1], kInfinity, &band.high) || !(band.low < band.high)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "'", text, "' is not LO-HI in m/s with LO < HI (either side may be empty: 20-)"));
  }
  return band;
}

std::string SpeedBandName(const SpeedBand& band) {
  return absl::StrCat(std::isinf(band.low) ? "" : absl::StrCat(band.low), "-",
                      std::isinf(band.high) ? "" : absl::StrCat(band.high));
}

Distribution Summarize(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  auto percentile = [&](double q) {
    const double rank = q * static_cast<double>(values.size() - 1);
    const size_t below = static_cast<size_t>(std::floor(rank));
    const size_t above = std::min(below + 1, values.size() - 1);
    return values[below] + (values[above] - values[below]) * (rank - static_cast<double>(below));
  };
  return {std::accumulate(values.begin(), values.end(), 0.0) / static_cast<double>(values.size()),
          values.front(),
          percentile(0.1),
          percentile(0.5),
          percentile(0.9),
          values.back()};
}

std::vector<SpeedBand> SpeedBandsBetween(absl::Span<const double> edges) {
  std::vector<SpeedBand> bands;
  double low = -kInfinity;
  for (double edge : edges) {
    bands.push_back({low, edge});
    low = edge;
  }
  bands.push_back({low, kInfinity});
  return bands;
}

PieceStatistics ComputePieceStatistics(const Dataset& dataset, std::optional<Split> split,
                                       const std::vector<SpeedBand>& speed_bands) {
  PieceStatistics s;
  for (const SpeedBand& band : speed_bands) s.speed_bands.push_back({band});

  std::vector<double> speeds, lateral;
  std::set<std::tuple<uint32_t, int32_t, int32_t>> egos;
  for (size_t i = 0; i < dataset.size(); ++i) {
    const PieceInfo& p = dataset.pieces[i];
    if (split && p.split != *split) continue;
    egos.insert({p.source, p.period, p.vehicle_id});
    speeds.push_back(EgoSpeedMs(dataset.scene(i)));
    lateral.push_back(EgoLateralMotionFt(dataset.scene(i)));
    for (SpeedBandCount& b : s.speed_bands) b.pieces += b.band.Contains(speeds.back());
    ++s.by_present_neighbours[PresentNeighbours(p.slots)];
  }
  s.pieces = static_cast<int64_t>(speeds.size());
  s.egos = static_cast<int64_t>(egos.size());
  if (!speeds.empty()) {
    s.speed_ms = Summarize(std::move(speeds));
    s.lateral_motion_ft = Summarize(std::move(lateral));
  }
  return s;
}

}  // namespace trajpred
