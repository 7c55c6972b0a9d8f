// What traffic looks like, read from recorded tracks of any source (NGSIM or SUMO FCD, through
// model/tracks), so that a simulated corridor can be compared with the real chunk distribution by
// distribution: the same samples from both, and the distances between them.
//
// The samples, taken at every 10 Hz row of a vehicle that lies in the chosen lanes, frames and
// stretch of road (TrafficStatsOptions):
//   speed (m/s): the longitudinal displacement over the second centred on the row,
//     (y(t + 0.5 s) − y(t − 0.5 s)) / 1 s; rows less than 0.5 s from either end of their track
//     give none. The one-second window smooths NGSIM's position noise; SUMO's is smoothed alike.
//   acceleration (m/s²): (speed(t + 0.5 s) − speed(t − 0.5 s)) / 1 s, both speeds as above.
//   headway (s): the time gap to the leader in the same lane, the own-lane preceding vehicle of
//     the neighbour search (model/scene/neighbours.h, geometric): front-to-front spacing / the
//     row's speed, as NGSIM's Time_Headway; none without a leader or below min_headway_speed_ms.
//   spacing (m): that front-to-front spacing itself.
//   lane offset (m): lateral position − the lane's centre, positive to the right; the centre is
//     the median lateral position of the sampled rows in that lane, so no lane width is assumed
//     (NGSIM's lanes are not SUMO's 3.2 m).
//   neighbour occupancy: the share of the 8 neighbour slots the neighbour search fills.
// The stretch of road is also the field of view: the neighbour search (and so the leader, the
// headway and the occupancy) sees only the vehicles on it, in any lane, as NGSIM's cameras see
// only their 640 m; a simulated corridor cut to a stretch as long reads as the chunk does.
// Samples are rounded to a millionth of their unit (below that is unit-conversion noise).
//   lane changes per km, one sample per vehicle: the changes of lane number between consecutive
//     sampled rows, over the longitudinal distance those rows cover; vehicles covering less than
//     min_lane_change_distance_m give none (a short track's rate is mostly noise).
#ifndef TRAJPRED_MODEL_TRAFFIC_TRAFFIC_STATS_H_
#define TRAJPRED_MODEL_TRAFFIC_TRAFFIC_STATS_H_

#include <array>
#include <cstdint>
#include <limits>
#include <set>
#include <vector>

#include "absl/types/span.h"
#include "model/tracks/track.h"

namespace trajpred {

struct TrafficStatsOptions {
  std::set<int32_t> lanes = {1, 2, 3, 4, 5};
  int32_t first_frame = std::numeric_limits<int32_t>::min();
  int32_t last_frame = std::numeric_limits<int32_t>::max();
  // Longitudinal bounds of the road stretch sampled, in metres of the tracks' y.
  double first_y_m = -std::numeric_limits<double>::infinity();
  double last_y_m = std::numeric_limits<double>::infinity();
  double min_headway_speed_ms = 1.0;
  double min_lane_change_distance_m = 100.0;
};

enum class TrafficMeasure {
  kSpeed,
  kAcceleration,
  kHeadway,
  kSpacing,
  kLaneOffset,
  kNeighbourOccupancy,
  kLaneChangesPerKm,
};
inline constexpr int kTrafficMeasures = 7;
inline constexpr std::array<TrafficMeasure, kTrafficMeasures> kAllTrafficMeasures = {
    TrafficMeasure::kSpeed,           TrafficMeasure::kAcceleration,
    TrafficMeasure::kHeadway,         TrafficMeasure::kSpacing,
    TrafficMeasure::kLaneOffset,      TrafficMeasure::kNeighbourOccupancy,
    TrafficMeasure::kLaneChangesPerKm};
// "speed_m_s", "acceleration_m_s2", "headway_s", "spacing_m", "lane_offset_m",
// "neighbour_occupancy", "lane_changes_per_km".
const char* TrafficMeasureName(TrafficMeasure m);

struct TrafficSamples {
  std::array<std::vector<double>, kTrafficMeasures> values;
  int64_t rows = 0;      // rows sampled
  int64_t vehicles = 0;  // vehicles with at least one sampled row
  int64_t lane_changes = 0;
  double vehicle_km = 0;  // longitudinal distance covered by the sampled rows, all vehicles

  std::vector<double>& of(TrafficMeasure m) { return values[static_cast<int>(m)]; }
  const std::vector<double>& of(TrafficMeasure m) const { return values[static_cast<int>(m)]; }
};

// Appends the samples of one recording (its tracks in feet, 10 Hz) to `out`.
void AddTrafficSamples(const Recording& recording, const TrafficStatsOptions& options,
                       TrafficSamples* out);

// Percentiles by linear interpolation between closest ranks (numpy's default); `values` must
// not be empty.
double Quantile(std::vector<double> values, double q);

// Two-sample distances; both spans must be non-empty. Kolmogorov–Smirnov: the largest gap
// between the two empirical CDFs, in [0, 1]. Wasserstein-1: the area between them, in the
// values' unit. Both are 0 for identical samples.
double KolmogorovSmirnov(absl::Span<const double> a, absl::Span<const double> b);
double Wasserstein1(absl::Span<const double> a, absl::Span<const double> b);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_TRAFFIC_TRAFFIC_STATS_H_
