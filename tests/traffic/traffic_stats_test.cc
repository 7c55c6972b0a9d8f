#include "model/traffic/traffic_stats.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <vector>

#include "model/core/scene_layout.h"

namespace trajpred {
namespace {

using ::testing::DoubleNear;
using ::testing::Each;
using ::testing::ElementsAre;
using ::testing::IsEmpty;
using ::testing::SizeIs;

// Position (m) at frame f: {lane, lateral x, longitudinal y}.
struct At {
  int32_t lane;
  double x_m;
  double y_m;
};

// Adds a vehicle present at frames first … last; ids must be added in increasing order.
void AddVehicle(Recording* r, int32_t id, int32_t first, int32_t last,
                const std::function<At(int32_t)>& at) {
  Track t{id, first, r->rows.size(), static_cast<size_t>(last - first + 1)};
  for (int32_t f = first; f <= last; ++f) {
    const At a = at(f);
    TrackRow row;
    row.vehicle_id = id;
    row.frame = f;
    row.lane = a.lane;
    row.x = a.x_m / kMetresPerFoot;
    row.y = a.y_m / kMetresPerFoot;
    r->rows.push_back(row);
  }
  r->tracks.push_back(t);
}

TEST(TrafficStatsTest, AFollowerAtConstantSpeedHasItsHeadwayAndSpacing) {
  Recording r;
  // Both at 10 m/s in lane 2 (lateral 5 m), the leader 20 m ahead.
  AddVehicle(&r, 1, 0, 99, [](int32_t f) { return At{2, 5.0, 100 + 1.0 * f}; });
  AddVehicle(&r, 2, 0, 99, [](int32_t f) { return At{2, 5.0, 120 + 1.0 * f}; });
  TrafficSamples s;
  AddTrafficSamples(r, {}, &s);
  EXPECT_EQ(s.rows, 200);
  EXPECT_EQ(s.vehicles, 2);
  // Rows within 0.5 s of either end give no speed, within 1 s no acceleration.
  EXPECT_THAT(s.of(TrafficMeasure::kSpeed), SizeIs(2 * 90));
  EXPECT_THAT(s.of(TrafficMeasure::kSpeed), Each(DoubleNear(10, 1e-9)));
  EXPECT_THAT(s.of(TrafficMeasure::kAcceleration), SizeIs(2 * 80));
  EXPECT_THAT(s.of(TrafficMeasure::kAcceleration), Each(DoubleNear(0, 1e-9)));
  // Only the follower has a leader.
  EXPECT_THAT(s.of(TrafficMeasure::kSpacing), SizeIs(90));
  EXPECT_THAT(s.of(TrafficMeasure::kSpacing), Each(DoubleNear(20, 1e-9)));
  EXPECT_THAT(s.of(TrafficMeasure::kHeadway), Each(DoubleNear(2, 1e-9)));
  // Each fills one slot of the other's eight: its own-lane preceding or following.
  EXPECT_THAT(s.of(TrafficMeasure::kNeighbourOccupancy), Each(DoubleNear(1.0 / 8, 1e-12)));
  EXPECT_THAT(s.of(TrafficMeasure::kLaneOffset), Each(DoubleNear(0, 1e-9)));
  EXPECT_EQ(s.lane_changes, 0);
  EXPECT_NEAR(s.vehicle_km, 2 * 0.099, 1e-9);
}

TEST(TrafficStatsTest, ConstantAccelerationIsMeasuredExactly) {
  Recording r;
  // y = 5 t + 0.5 · 2 t², t = f / 10: 2 m/s².
  AddVehicle(&r, 1, 0, 59, [](int32_t f) {
    const double t = f / 10.0;
    return At{1, 1.6, 5 * t + t * t};
  });
  TrafficSamples s;
  AddTrafficSamples(r, {}, &s);
  EXPECT_THAT(s.of(TrafficMeasure::kAcceleration), SizeIs(40));
  EXPECT_THAT(s.of(TrafficMeasure::kAcceleration), Each(DoubleNear(2, 1e-9)));
  // The speed at frame 5 (t = 0.5 s) is 5 + 2 · 0.5.
  EXPECT_NEAR(s.of(TrafficMeasure::kSpeed)[0], 6, 1e-9);
  // No leader, no headway.
  EXPECT_THAT(s.of(TrafficMeasure::kHeadway), IsEmpty());
}

TEST(TrafficStatsTest, HeadwayNeedsTheMinimumSpeed) {
  Recording r;
  AddVehicle(&r, 1, 0, 29, [](int32_t f) { return At{3, 8, 0.05 * f}; });  // 0.5 m/s
  AddVehicle(&r, 2, 0, 29, [](int32_t f) { return At{3, 8, 10 + 0.05 * f}; });
  TrafficSamples s;
  AddTrafficSamples(r, {}, &s);
  EXPECT_THAT(s.of(TrafficMeasure::kSpacing), SizeIs(20));
  EXPECT_THAT(s.of(TrafficMeasure::kHeadway), IsEmpty());
  TrafficStatsOptions o;
  o.min_headway_speed_ms = 0.1;
  TrafficSamples t;
  AddTrafficSamples(r, o, &t);
  EXPECT_THAT(t.of(TrafficMeasure::kHeadway), Each(DoubleNear(20, 1e-9)));
}

TEST(TrafficStatsTest, LaneChangesPerKmAndOffsetsFromTheLaneCentre) {
  Recording r;
  // 1 km at 20 m/s (501 rows): lane 1, then lane 2 from frame 100, lane 1 again from 300.
  AddVehicle(&r, 1, 0, 500, [](int32_t f) {
    const int32_t lane = f >= 100 && f < 300 ? 2 : 1;
    return At{lane, lane == 1 ? 1.5 : 4.9, 2.0 * f};
  });
  // 50 m only: too short for a rate, but its rows count.
  AddVehicle(&r, 2, 0, 25, [](int32_t f) { return At{1, 1.9, 3000 + 2.0 * f}; });
  TrafficSamples s;
  AddTrafficSamples(r, {}, &s);
  EXPECT_EQ(s.lane_changes, 2);
  EXPECT_NEAR(s.vehicle_km, 1.05, 1e-9);
  EXPECT_THAT(s.of(TrafficMeasure::kLaneChangesPerKm), ElementsAre(DoubleNear(2, 1e-9)));
  // Lane 1's centre is the median of its 301 + 26 rows, 1.5 m: vehicle 2 is 0.4 m right of it.
  const std::vector<double>& offsets = s.of(TrafficMeasure::kLaneOffset);
  ASSERT_THAT(offsets, SizeIs(527));
  int right = 0;
  for (double o : offsets) {
    EXPECT_TRUE(std::abs(o) < 1e-9 || std::abs(o - 0.4) < 1e-9) << o;
    right += o > 0.2;
  }
  EXPECT_EQ(right, 26);
}

TEST(TrafficStatsTest, RowsOutsideTheLanesFramesOrRoadAreNotSampled) {
  Recording r;
  AddVehicle(&r, 1, 0, 99, [](int32_t f) { return At{f < 50 ? 6 : 5, 17, 1.0 * f}; });
  TrafficStatsOptions o;
  o.last_frame = 79;
  o.first_y_m = 59.5;  // frame 60 is at 60 m, give or take the rounding through feet
  TrafficSamples s;
  AddTrafficSamples(r, o, &s);
  EXPECT_EQ(s.rows, 20);  // frames 60 … 79: lane 5, y ≥ 60 m, frame ≤ 79
  EXPECT_EQ(s.lane_changes, 0);
  // The speed window may reach beyond the bounds: the track is the vehicle's motion.
  EXPECT_THAT(s.of(TrafficMeasure::kSpeed), SizeIs(20));
}

TEST(TrafficStatsTest, QuantilesInterpolateLinearly) {
  EXPECT_DOUBLE_EQ(Quantile({4, 1, 3, 2}, 0.5), 2.5);
  EXPECT_DOUBLE_EQ(Quantile({4, 1, 3, 2}, 0.25), 1.75);
  EXPECT_DOUBLE_EQ(Quantile({4, 1, 3, 2}, 1), 4);
  EXPECT_DOUBLE_EQ(Quantile({7}, 0.05), 7);
}

TEST(TrafficStatsTest, DistancesOfIdenticalSamplesAreZero) {
  const std::vector<double> a = {3, 1, 4, 1, 5, 9, 2, 6};
  std::vector<double> b = a;
  std::reverse(b.begin(), b.end());
  EXPECT_EQ(KolmogorovSmirnov(a, b), 0);
  EXPECT_EQ(Wasserstein1(a, b), 0);
}

TEST(TrafficStatsTest, DistancesHaveTheirKnownValues) {
  EXPECT_DOUBLE_EQ(KolmogorovSmirnov({0}, {1}), 1);
  EXPECT_DOUBLE_EQ(Wasserstein1({0}, {1}), 1);
  EXPECT_DOUBLE_EQ(KolmogorovSmirnov({0, 1}, {0, 2}), 0.5);
  EXPECT_DOUBLE_EQ(Wasserstein1({0, 1}, {0, 2}), 0.5);
  // A shift by c moves the CDF by c: W1 = c; KS is 1 once the samples no longer overlap.
  EXPECT_DOUBLE_EQ(Wasserstein1({1, 2, 3}, {3.5, 4.5, 5.5}), 2.5);
  EXPECT_DOUBLE_EQ(KolmogorovSmirnov({1, 2, 3}, {3.5, 4.5, 5.5}), 1);
  EXPECT_DOUBLE_EQ(KolmogorovSmirnov({1, 2, 3, 4}, {2.5}), 0.5);
  // Sizes differ: {0, 0, 1} against {0, 1}: F jumps to 2/3 and 1/2 at 0.
  EXPECT_DOUBLE_EQ(KolmogorovSmirnov({0, 0, 1}, {0, 1}), 1.0 / 6);
  EXPECT_DOUBLE_EQ(Wasserstein1({0, 0, 1}, {0, 1}), 1.0 / 6);
}

}  // namespace
}  // namespace trajpred
