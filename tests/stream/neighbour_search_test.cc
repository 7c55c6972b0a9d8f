// FrameNeighbours (sorted lanes, binary search) gives exactly the slots of the linear scan
// FindNeighboursAt, the reference, on random frames made to hit ties in y and |Δy|, lane edges,
// lanes 0 and the int32 ends, rounding ties far from the origin, and both neighbour modes.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

#include "model/scene/neighbours.h"

namespace trajpred {
namespace {

struct FrameShape {
  int vehicles;
  int lanes;
  int32_t first_lane;
  double y_span;    // metres
  double y_origin;  // the frame's offset along the road
  bool snap;        // y on a coarse grid: many equal y and equal |Δy| on both sides
};

std::vector<VehicleState> RandomFrame(const FrameShape& shape, std::mt19937_64& rng) {
  std::uniform_int_distribution<int> lane(0, shape.lanes - 1);
  std::uniform_real_distribution<double> y(0, shape.y_span);
  std::vector<int32_t> ids(shape.vehicles);
  for (int i = 0; i < shape.vehicles; ++i) ids[i] = 1 + i * 3;
  std::shuffle(ids.begin(), ids.end(), rng);
  std::vector<VehicleState> frame;
  for (int i = 0; i < shape.vehicles; ++i) {
    VehicleState v;
    v.id = ids[i];
    v.lane = static_cast<int32_t>(int64_t{shape.first_lane} + lane(rng));
    v.y = shape.y_origin + (shape.snap ? std::floor(y(rng) / 5) * 5 : y(rng));
    v.x = 3.7 * v.lane;
    // Columns mode: some real ids, some absent ones, some none.
    std::uniform_int_distribution<int> pick(0, shape.vehicles + 3);
    const int p = pick(rng), f = pick(rng);
    v.preceding = p < shape.vehicles ? ids[p] : (p == shape.vehicles ? 0 : 999'999);
    v.following = f < shape.vehicles ? ids[f] : (f == shape.vehicles ? 0 : 999'999);
    frame.push_back(v);
  }
  return frame;
}

void ExpectSameAsReference(const std::vector<VehicleState>& frame) {
  const FrameNeighbours search(frame);
  for (int i = 0; i < static_cast<int>(frame.size()); ++i) {
    for (NeighbourMode mode : {NeighbourMode::kGeometric, NeighbourMode::kColumns}) {
      const Neighbours want = FindNeighboursAt(frame, i, mode);
      const Neighbours got = search.At(i, mode);
      ASSERT_EQ(got.index, want.index)
          << "ego " << frame[i].id << " lane " << frame[i].lane << " y " << frame[i].y
          << (mode == NeighbourMode::kGeometric ? " geometric" : " columns");
      ASSERT_EQ(got.ids, want.ids);
    }
  }
}

TEST(FrameNeighbours, MatchesTheLinearScanOnRandomFrames) {
  const FrameShape shapes[] = {
      {1, 1, 1, 100, 0, false},
      {2, 2, 1, 100, 0, false},
      {40, 3, 1, 200, 0, false},
      {300, 6, 1, 800, 0, false},
      {200, 4, 0, 100, 0, true},  // ties in y and |Δy|, lane 0
      {200, 3, 1, 30, 0, true},   // dense ties
      {150, 3, std::numeric_limits<int32_t>::max() - 2, 500, 0, false},  // lane + 1 overflows
      {150, 3, std::numeric_limits<int32_t>::min(), 500, 0, false},      // lane − 1 overflows
      {200, 3, 1, 1e-6, 1e7, false},  // at the coordinate bound: |Δy| rounds, distinct y tie
      {200, 3, 1, 2e7, -1e7, false},  // across the origin at the bound
      {100, 1, 5, 100, 0, true},      // one lane: no side neighbours
      {100, 12, 1, 100, 0, false},    // sparse lanes: many lane edges
  };
  std::mt19937_64 rng(20261216);
  for (const FrameShape& shape : shapes) {
    for (int trial = 0; trial < 20; ++trial) {
      SCOPED_TRACE(::testing::Message()
                   << shape.vehicles << " vehicles, " << shape.lanes << " lanes from "
                   << shape.first_lane << ", trial " << trial);
      ExpectSameAsReference(RandomFrame(shape, rng));
    }
  }
}

TEST(FrameNeighbours, RoundingTiesGoToTheSmallerIdAsInTheLinearScan) {
  // Far from the ego, neighbouring doubles give the same |Δy|: ids decide, not y.
  const double far = 1e7;
  std::vector<VehicleState> frame = {{1, 2, 0, -far}};
  double y = 1e-9;
  for (int32_t id = 40; id > 10; --id) {
    frame.push_back({id, 1, 0, y});
    frame.push_back({id + 100, 3, 0, -y - 2 * far});
    y = std::nextafter(y, 1.0);
  }
  ExpectSameAsReference(frame);
}

TEST(FrameNeighbours, NonFiniteOrDuplicateInputReturns) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  const std::vector<VehicleState> frame = {{1, 1, 0, nan},  {1, 1, 0, 5},   {2, 2, 0, inf},
                                           {3, 2, 0, -inf}, {4, 3, 0, nan}, {5, 3, 0, 7}};
  const FrameNeighbours search(frame);
  for (int i = 0; i < static_cast<int>(frame.size()); ++i) {
    for (NeighbourMode mode : {NeighbourMode::kGeometric, NeighbourMode::kColumns}) {
      const Neighbours n = search.At(i, mode);
      EXPECT_EQ(n.index[kEgoSlot], i);
      for (int s = 0; s < kSlots; ++s) {
        EXPECT_TRUE(n.index[s] == kNoVehicle ||
                    (n.index[s] >= 0 && n.index[s] < static_cast<int>(frame.size())));
      }
    }
  }
}

TEST(FrameNeighbours, AHundredThousandVehiclesTakeSecondsNotMinutes) {
  // The linear scan for every ego would take minutes here (10^10 pairs).
  std::mt19937_64 rng(7);
  const std::vector<VehicleState> frame = RandomFrame({100'000, 6, 1, 50'000, 0, false}, rng);
  const auto start = std::chrono::steady_clock::now();
  const FrameNeighbours search(frame);
  int64_t found = 0;
  for (int i = 0; i < static_cast<int>(frame.size()); ++i) {
    found += kSlots - search.At(i, NeighbourMode::kGeometric).missing();
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_GT(found, 800'000);
  EXPECT_LT(seconds, 20.0) << "0.45-1.2 s in the release build on the loaded 2-core machine";
}

}  // namespace
}  // namespace trajpred
