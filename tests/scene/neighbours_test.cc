// The eight-neighbour search (model/scene/neighbours.h): FindNeighbours on hand-made frames, slot
// by slot; then FrameNeighbours (sorted lanes, binary search) against the linear scan
// FindNeighboursAt, the reference, on random frames made to hit ties in y and |Δy|, lane edges,
// lanes 0 and the int32 ends, rounding ties far from the origin, and both neighbour modes.
#include "model/scene/neighbours.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

namespace trajpred {
namespace {

using ::testing::ElementsAre;

// Ego 50 in lane 2 at y 100. Lane 1: 11 (y 60), 12 (y 95), 13 (y 130), 14 (y 170).
// Lane 2: 21 (y 40), 22 (y 80), 23 (y 140), 24 (y 200). Lane 3: 31 (y 90), 32 (y 108), 33 (y 150).
// Lane 4: 41 (y 100), not a neighbour of a lane-2 ego.
std::vector<VehicleState> Frame() {
  return {{11, 1, 6, 60},   {12, 1, 6, 95},   {13, 1, 6, 130},  {14, 1, 6, 170}, {21, 2, 18, 40},
          {22, 2, 18, 80},  {23, 2, 18, 140}, {24, 2, 18, 200}, {31, 3, 30, 90}, {32, 3, 30, 108},
          {33, 3, 30, 150}, {41, 4, 42, 100}, {50, 2, 18, 100}};
}

TEST(NeighboursTest, FindsAllEightGeometrically) {
  absl::StatusOr<Neighbours> n = FindNeighbours(Frame(), 50, NeighbourMode::kGeometric);
  ASSERT_TRUE(n.ok());
  // Left nearest 12 (|Δy| 5) with its follower 11 and leader 13; own 22 behind, 23 ahead;
  // right nearest 32 (|Δy| 8) with 31 behind and 33 ahead.
  EXPECT_THAT(n->ids, ElementsAre(11, 12, 13, 22, 50, 23, 31, 32, 33));
  EXPECT_TRUE(n->complete());
  const std::vector<VehicleState> f = Frame();
  for (int s = 0; s < kSlots; ++s) EXPECT_EQ(f[n->index[s]].id, n->ids[s]);
}

TEST(NeighboursTest, ResultDoesNotDependOnOrder) {
  std::vector<VehicleState> f = Frame();
  std::mt19937 rng(1);
  for (int trial = 0; trial < 20; ++trial) {
    std::shuffle(f.begin(), f.end(), rng);
    EXPECT_THAT(FindNeighbours(f, 50, NeighbourMode::kGeometric)->ids,
                ElementsAre(11, 12, 13, 22, 50, 23, 31, 32, 33));
  }
}

TEST(NeighboursTest, LeftmostLaneHasNoLeftNeighbours) {
  absl::StatusOr<Neighbours> n = FindNeighbours(Frame(), 12, NeighbourMode::kGeometric);
  ASSERT_TRUE(n.ok());
  // Ego 12 (lane 1, y 95): own 11 behind, 13 ahead; right lane 2 nearest is 50 (y 100, |Δy| 5).
  EXPECT_THAT(n->ids, ElementsAre(kNoVehicle, kNoVehicle, kNoVehicle, 11, 12, 13, 22, 50, 23));
  EXPECT_EQ(n->missing(), 3);
  EXPECT_FALSE(n->complete());
}

TEST(NeighboursTest, FrontAndBackOfALaneAreMissing) {
  // 24 leads lane 2, 21 trails it.
  EXPECT_EQ(FindNeighbours(Frame(), 24, NeighbourMode::kGeometric)->ids[5], kNoVehicle);
  EXPECT_EQ(FindNeighbours(Frame(), 24, NeighbourMode::kGeometric)->ids[3], 23);
  EXPECT_EQ(FindNeighbours(Frame(), 21, NeighbourMode::kGeometric)->ids[3], kNoVehicle);
  // The right nearest of 50 without anyone behind it in lane 3.
  std::vector<VehicleState> f = Frame();
  f.erase(std::find_if(f.begin(), f.end(), [](const VehicleState& v) { return v.id == 31; }));
  absl::StatusOr<Neighbours> n = FindNeighbours(f, 50, NeighbourMode::kGeometric);
  EXPECT_THAT(n->ids, ElementsAre(11, 12, 13, 22, 50, 23, kNoVehicle, 32, 33));
  EXPECT_EQ(n->index[6], kNoVehicle);
}

TEST(NeighboursTest, TiesGoToTheSmallerId) {
  // Two left-lane vehicles equally far (5 ft behind and ahead), and two own-lane vehicles at
  // the same y ahead.
  std::vector<VehicleState> f = {
      {7, 1, 6, 105}, {3, 1, 6, 95}, {9, 2, 18, 120}, {8, 2, 18, 120}, {5, 2, 18, 100}};
  absl::StatusOr<Neighbours> n = FindNeighbours(f, 5, NeighbourMode::kGeometric);
  EXPECT_EQ(n->ids[1], 3);
  EXPECT_EQ(n->ids[2], 7);
  EXPECT_EQ(n->ids[5], 8);
  // A vehicle at the ego's very y counts as ahead when its id is larger, behind when smaller.
  f = {{4, 2, 18, 100}, {6, 2, 18, 100}, {5, 2, 18, 100}};
  n = FindNeighbours(f, 5, NeighbourMode::kGeometric);
  EXPECT_EQ(n->ids[3], 4);
  EXPECT_EQ(n->ids[5], 6);
}

TEST(NeighboursTest, ColumnsModeTakesPrecedingAndFollowingFields) {
  std::vector<VehicleState> f = Frame();
  for (VehicleState& v : f) {
    if (v.id == 50) v.preceding = 24, v.following = 21;   // not the geometric ones
    if (v.id == 12) v.preceding = 14, v.following = 0;    // none behind
    if (v.id == 32) v.preceding = 33, v.following = 999;  // not in the frame
  }
  absl::StatusOr<Neighbours> n = FindNeighbours(f, 50, NeighbourMode::kColumns);
  ASSERT_TRUE(n.ok());
  EXPECT_THAT(n->ids, ElementsAre(kNoVehicle, 12, 14, 21, 50, 24, kNoVehicle, 32, 33));
}

TEST(NeighboursTest, UnknownEgoIsNotFound) {
  absl::StatusOr<Neighbours> n = FindNeighbours(Frame(), 77, NeighbourMode::kGeometric);
  ASSERT_FALSE(n.ok());
  EXPECT_EQ(n.status().code(), absl::StatusCode::kNotFound);
  EXPECT_FALSE(FindNeighbours({}, 1, NeighbourMode::kGeometric).ok());
}

TEST(NeighboursTest, AloneOnTheRoad) {
  std::vector<VehicleState> f = {{1, 3, 30, 0}};
  absl::StatusOr<Neighbours> n = FindNeighbours(f, 1, NeighbourMode::kGeometric);
  EXPECT_EQ(n->missing(), 8);
  EXPECT_EQ(n->ids[kEgoSlot], 1);
}

// The stream fuzzer's finding: the side lanes of a lane at either end of int32 overflowed
// (undefined; in practice lane 2147483647's right lane wrapped round to lane -2147483648).
TEST(NeighboursTest, LanesAtTheEndsOfInt32HaveNoWrappedNeighbours) {
  constexpr int32_t kMax = std::numeric_limits<int32_t>::max();
  constexpr int32_t kMin = std::numeric_limits<int32_t>::min();
  const std::vector<VehicleState> f = {{1, kMax, 0, 0}, {2, kMin, 0, 0}, {3, kMax - 1, 0, 5}};
  absl::StatusOr<Neighbours> top = FindNeighbours(f, 1, NeighbourMode::kGeometric);
  ASSERT_TRUE(top.ok());
  EXPECT_THAT(top->ids, ElementsAre(-1, 3, -1, -1, 1, -1, -1, -1, -1));
  absl::StatusOr<Neighbours> bottom = FindNeighbours(f, 2, NeighbourMode::kGeometric);
  ASSERT_TRUE(bottom.ok());
  EXPECT_EQ(bottom->missing(), 8);
}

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

TEST(FrameNeighboursTest, MatchesTheLinearScanOnRandomFrames) {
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

TEST(FrameNeighboursTest, RoundingTiesGoToTheSmallerIdAsInTheLinearScan) {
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

TEST(FrameNeighboursTest, NonFiniteOrDuplicateInputReturns) {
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

TEST(FrameNeighboursTest, AHundredThousandVehiclesAreSearchedInOnePass) {
  // The linear scan for every ego would take minutes here (10^10 pairs); the sorted search takes
  // about a second, so the test's own timeout, not a clock in the test, catches a quadratic search.
  std::mt19937_64 rng(7);
  const std::vector<VehicleState> frame = RandomFrame({100'000, 6, 1, 50'000, 0, false}, rng);
  const FrameNeighbours search(frame);
  int64_t found = 0;
  for (int i = 0; i < static_cast<int>(frame.size()); ++i) {
    found += kSlots - search.At(i, NeighbourMode::kGeometric).missing();
  }
  EXPECT_GT(found, 800'000);
}

}  // namespace
}  // namespace trajpred
