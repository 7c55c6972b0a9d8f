// What the models see of a dataset's egos, piece for piece, so that the same figures describe any
// source (NGSIM or SUMO) alike: the ego's speed at the current frame and its lateral motion over
// the history, read from the scene alone. `trajpred dataset-stats` prints them; `trajpred merge
// --speed` selects pieces by the same speed.
#ifndef TRAJPRED_MODEL_DATASET_PIECE_STATISTICS_H_
#define TRAJPRED_MODEL_DATASET_PIECE_STATISTICS_H_

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/types/span.h"
#include "model/dataset/dataset.h"

namespace trajpred {

// The ego's speed at the current frame t in m/s: the distance between its last two history
// points (t - 0.2 s and t) over 0.2 s. `scene` holds kSceneFloats.
double EgoSpeedMs(const float* scene);
// |x(t) - x(t - 3 s)| in feet: how far the ego moved across the road over its history.
double EgoLateralMotionFt(const float* scene);

// A half-open speed range [low, high) in m/s; either side may be unbounded (±infinity).
struct SpeedBand {
  double low;
  double high;

  bool Contains(double speed) const { return low <= speed && speed < high; }
};

// "LO-HI" with an empty side for an unbounded one: "8-22", "20-", "-8". LO < HI, both numbers.
absl::StatusOr<SpeedBand> ParseSpeedBand(absl::string_view text);
// The form ParseSpeedBand reads: "8-22", "22-", "-8".
std::string SpeedBandName(const SpeedBand& band);

// Of a set of values: mean, extremes and percentiles (linear interpolation between closest
// ranks, numpy's default).
struct Distribution {
  double mean = 0, min = 0, p10 = 0, p50 = 0, p90 = 0, max = 0;
};
// `values` must not be empty.
Distribution Summarize(std::vector<double> values);

struct SpeedBandCount {
  SpeedBand band;
  int64_t pieces = 0;
};

struct PieceStatistics {
  int64_t pieces = 0;
  int64_t egos = 0;                         // distinct (source, period, vehicle id)
  std::vector<SpeedBandCount> speed_bands;  // the bands given, in order
  // The pieces by number of present neighbours (0 to 8, PresentNeighbours of their slot mask).
  std::array<int64_t, kSlots> by_present_neighbours = {};
  // Empty when there are no pieces.
  std::optional<Distribution> speed_ms;           // EgoSpeedMs
  std::optional<Distribution> lateral_motion_ft;  // EgoLateralMotionFt
};

// The bands that ascending `edges` cut the speeds into: {8, 22} gives [-inf, 8), [8, 22),
// [22, inf).
std::vector<SpeedBand> SpeedBandsBetween(absl::Span<const double> edges);

// The statistics of the pieces on one side of the split (all pieces when `split` is empty), with
// the pieces counted in each of `speed_bands`.
PieceStatistics ComputePieceStatistics(const Dataset& dataset, std::optional<Split> split,
                                       const std::vector<SpeedBand>& speed_bands);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_DATASET_PIECE_STATISTICS_H_
