#include "model/traffic/traffic_stats.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <utility>

#include "model/core/scene_layout.h"
#include "model/scene/neighbours.h"
#include "model/tracks/frame_index.h"

namespace trajpred {
namespace {

// Half the one-second window of the speed and the acceleration, in 10 Hz frames.
constexpr int kHalfWindow = 5;

bool OnTheStretch(double y_ft, const TrafficStatsOptions& o) {
  const double y_m = y_ft * kMetresPerFoot;
  return y_m >= o.first_y_m && y_m <= o.last_y_m;
}

bool Sampled(const TrackRow& r, const TrafficStatsOptions& o) {
  return o.lanes.count(r.lane) > 0 && r.frame >= o.first_frame && r.frame <= o.last_frame &&
         OnTheStretch(r.y, o);
}

// The speed (m/s) at row k of track t, or NaN too near either end.
double SpeedAt(const Recording& rec, const Track& t, int64_t k) {
  if (k < kHalfWindow || k + kHalfWindow >= static_cast<int64_t>(t.size)) return NAN;
  const double dy = rec.rows[t.begin + k + kHalfWindow].y - rec.rows[t.begin + k - kHalfWindow].y;
  return dy * kMetresPerFoot / (2 * kHalfWindow * 0.1);
}

// To a millionth of the unit: what lies below is the noise of converting between feet and
// metres, which would otherwise make equal values of two sources differ (KS counts any gap).
double Rounded(double v) { return std::round(v * 1e6) / 1e6; }

}  // namespace

const char* TrafficMeasureName(TrafficMeasure m) {
  switch (m) {
    case TrafficMeasure::kSpeed:
      return "speed_m_s";
    case TrafficMeasure::kAcceleration:
      return "acceleration_m_s2";
    case TrafficMeasure::kHeadway:
      return "headway_s";
    case TrafficMeasure::kSpacing:
      return "spacing_m";
    case TrafficMeasure::kLaneOffset:
      return "lane_offset_m";
    case TrafficMeasure::kNeighbourOccupancy:
      return "neighbour_occupancy";
    case TrafficMeasure::kLaneChangesPerKm:
      return "lane_changes_per_km";
  }
  return "?";
}

void AddTrafficSamples(const Recording& recording, const TrafficStatsOptions& options,
                       TrafficSamples* out) {
  if (recording.tracks.empty()) return;
  int32_t lo = recording.tracks[0].first_frame;
  int32_t hi = recording.tracks[0].last_frame();
  for (const Track& t : recording.tracks) {
    lo = std::min(lo, t.first_frame);
    hi = std::max(hi, t.last_frame());
  }
  lo = std::max(lo, options.first_frame);
  hi = std::min(hi, options.last_frame);

  const FrameIndex index(recording);
  std::vector<std::pair<int32_t, double>> lateral;  // (lane, x in m) of every sampled row
  auto add = [out](TrafficMeasure m, double v) { out->of(m).push_back(Rounded(v)); };
  std::vector<VehicleState> frame;  // the vehicles on the stretch, in every lane
  std::vector<int> at;              // their places in index.at(f)
  for (int32_t f = lo; f <= hi; ++f) {
    frame.clear();
    at.clear();
    const absl::Span<const VehicleState> all = index.at(f);
    for (int i = 0; i < static_cast<int>(all.size()); ++i) {
      if (!OnTheStretch(all[i].y, options)) continue;
      frame.push_back(all[i]);
      at.push_back(i);
    }
    if (frame.empty()) continue;
    const FrameNeighbours neighbours(frame);
    for (int i = 0; i < static_cast<int>(frame.size()); ++i) {
      const Track& t = index.track(f, at[i]);
      const TrackRow& r = recording.row(t, f);
      if (!Sampled(r, options)) continue;
      ++out->rows;
      lateral.emplace_back(r.lane, r.x * kMetresPerFoot);
      const Neighbours n = neighbours.At(i, NeighbourMode::kGeometric);
      add(TrafficMeasure::kNeighbourOccupancy,
          static_cast<double>(kSlots - 1 - n.missing()) / (kSlots - 1));
      const int64_t k = f - t.first_frame;
      const double v = SpeedAt(recording, t, k);
      if (std::isnan(v)) continue;
      add(TrafficMeasure::kSpeed, v);
      const double v_before = SpeedAt(recording, t, k - kHalfWindow);
      const double v_after = SpeedAt(recording, t, k + kHalfWindow);
      if (!std::isnan(v_before) && !std::isnan(v_after)) {
        add(TrafficMeasure::kAcceleration, (v_after - v_before) / (2 * kHalfWindow * 0.1));
      }
      const int leader = n.index[5];
      if (leader == kNoVehicle) continue;
      const double spacing = (frame[leader].y - r.y) * kMetresPerFoot;
      add(TrafficMeasure::kSpacing, spacing);
      if (v >= options.min_headway_speed_ms) {
        add(TrafficMeasure::kHeadway, spacing / v);
      }
    }
  }

  std::map<int32_t, std::vector<double>> by_lane;
  for (const auto& [lane, x] : lateral) by_lane[lane].push_back(x);
  std::map<int32_t, double> centre;
  for (const auto& [lane, xs] : by_lane) centre[lane] = Quantile(xs, 0.5);
  for (const auto& [lane, x] : lateral) {
    add(TrafficMeasure::kLaneOffset, x - centre[lane]);
  }

  for (const Track& t : recording.tracks) {
    bool any = false;
    int64_t changes = 0;
    double distance_m = 0;
    const TrackRow* previous = nullptr;
    for (size_t k = 0; k < t.size; ++k) {
      const TrackRow& r = recording.rows[t.begin + k];
      if (!Sampled(r, options)) {
        previous = nullptr;
        continue;
      }
      any = true;
      if (previous != nullptr) {
        changes += r.lane != previous->lane;
        distance_m += std::abs(r.y - previous->y) * kMetresPerFoot;
      }
      previous = &r;
    }
    if (!any) continue;
    ++out->vehicles;
    out->lane_changes += changes;
    out->vehicle_km += distance_m / 1000;
    if (distance_m >= options.min_lane_change_distance_m) {
      add(TrafficMeasure::kLaneChangesPerKm, changes / (distance_m / 1000));
    }
  }
}

double Quantile(std::vector<double> values, double q) {
  std::sort(values.begin(), values.end());
  const double at = q * static_cast<double>(values.size() - 1);
  const size_t below = static_cast<size_t>(std::floor(at));
  const size_t above = std::min(below + 1, values.size() - 1);
  return values[below] + (values[above] - values[below]) * (at - static_cast<double>(below));
}

namespace {

// Calls visit(value, next value, F_a(value), F_b(value)) at each distinct value of the two
// samples in ascending order (next is the last value again at the end).
template <typename Visit>
void WalkCdfs(absl::Span<const double> a_in, absl::Span<const double> b_in, Visit visit) {
  std::vector<double> a(a_in.begin(), a_in.end());
  std::vector<double> b(b_in.begin(), b_in.end());
  std::sort(a.begin(), a.end());
  std::sort(b.begin(), b.end());
  size_t i = 0, j = 0;
  while (i < a.size() || j < b.size()) {
    const double v = j == b.size() || (i < a.size() && a[i] <= b[j]) ? a[i] : b[j];
    while (i < a.size() && a[i] == v) ++i;
    while (j < b.size() && b[j] == v) ++j;
    double next = v;
    if (i < a.size()) next = a[i];
    if (j < b.size() && (i == a.size() || b[j] < next)) next = b[j];
    visit(v, next, static_cast<double>(i) / a.size(), static_cast<double>(j) / b.size());
  }
}

}  // namespace

double KolmogorovSmirnov(absl::Span<const double> a, absl::Span<const double> b) {
  double d = 0;
  WalkCdfs(a, b, [&](double, double, double fa, double fb) { d = std::max(d, std::abs(fa - fb)); });
  return d;
}

double Wasserstein1(absl::Span<const double> a, absl::Span<const double> b) {
  double w = 0;
  WalkCdfs(a, b, [&](double v, double next, double fa, double fb) {
    w += std::abs(fa - fb) * (next - v);
  });
  return w;
}

}  // namespace trajpred
