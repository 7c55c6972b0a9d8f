// Time-blocked folds on synthetic timelines: every piece tested once, blocks contiguous in time,
// no training window within the gap of a test window, no test ego in training as ego or as
// neighbour.
#include "model/training/time_blocked_folds.h"

#include <algorithm>
#include <map>
#include <random>
#include <set>
#include <tuple>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace trajpred {
namespace {

using Vehicle = std::tuple<uint32_t, int32_t, int32_t>;

// Two recording periods; in each, vehicles enter every 40 frames and stay 500 frames, with a
// piece every 10 frames whose slots hold up to eight of the vehicles present at that frame.
Dataset Timelines() {
  Dataset d;
  std::mt19937_64 rng(5);
  for (int32_t period : {1, 2}) {
    const int vehicles = period == 1 ? 60 : 25;
    for (int v = 0; v < vehicles; ++v) {
      const int32_t enter = 40 * v;
      for (int32_t t = enter + 30; t + 50 < enter + 500; t += 10) {
        PieceInfo p;
        p.period = period;
        p.vehicle_id = v;
        p.frame = t;
        std::fill(std::begin(p.neighbour_ids), std::end(p.neighbour_ids), kNoNeighbourId);
        int slot = 0;
        for (int u = std::max(0, v - 12); u <= v + 12 && slot < kSlots; ++u) {
          if (u == v || u >= vehicles || 40 * u > t || 40 * u + 500 <= t) continue;
          if (rng() % 3 == 0) continue;
          if (slot == kEgoSlot) ++slot;
          if (slot < kSlots) p.neighbour_ids[slot++] = u;
        }
        p.neighbour_ids[kEgoSlot] = v;
        d.pieces.push_back(p);
      }
    }
  }
  std::shuffle(d.pieces.begin(), d.pieces.end(), rng);  // the folds must not rely on the order
  return d;
}

std::vector<size_t> AllIndices(const Dataset& d) {
  std::vector<size_t> all(d.size());
  for (size_t i = 0; i < all.size(); ++i) all[i] = i;
  return all;
}

TEST(TimeBlockedFoldsTest, NoTrainingPieceSharesTimeOrAVehicleWithTheTestBlock) {
  const Dataset d = Timelines();
  const TimeBlockOptions o{.folds = 4};
  absl::StatusOr<std::vector<TimeBlockedFold>> folds = TimeBlockedFolds(d, AllIndices(d), o);
  ASSERT_TRUE(folds.ok()) << folds.status();
  ASSERT_EQ(folds->size(), 4u);
  std::vector<int> tested(d.size(), 0);
  size_t dropped_by_gap = 0;
  for (const TimeBlockedFold& f : *folds) {
    ASSERT_FALSE(f.test.empty());
    ASSERT_FALSE(f.train.empty());
    EXPECT_EQ(f.test.size() + f.train.size() + f.dropped_by_gap + f.dropped_by_vehicle, d.size());
    dropped_by_gap += f.dropped_by_gap;
    std::set<Vehicle> test_egos;
    for (size_t i : f.test) {
      ++tested[i];
      test_egos.insert({d.pieces[i].source, d.pieces[i].period, d.pieces[i].vehicle_id});
    }
    const std::set<size_t> test(f.test.begin(), f.test.end());
    for (size_t j : f.train) {
      const PieceInfo& p = d.pieces[j];
      ASSERT_FALSE(test.count(j));
      for (int s = 0; s < kSlots; ++s) {
        EXPECT_FALSE(test_egos.count({p.source, p.period, p.neighbour_ids[s]}))
            << "piece " << j << " has a test ego in slot " << s;
      }
      for (size_t i : f.test) {
        const PieceInfo& q = d.pieces[i];
        if (q.period != p.period) continue;
        // Windows [t − 30, t + 50]: at least 80 frames between them.
        EXPECT_TRUE(p.frame + 50 + 80 <= q.frame - 30 || p.frame - 30 >= q.frame + 50 + 80)
            << "training frame " << p.frame << ", test frame " << q.frame;
      }
    }
  }
  // Every piece tested exactly once.
  for (size_t i = 0; i < d.size(); ++i) EXPECT_EQ(tested[i], 1) << i;
  EXPECT_GT(dropped_by_gap, 0u);
}

TEST(TimeBlockedFoldsTest, BlocksAreContiguousAndBalancedPerTimeline) {
  const Dataset d = Timelines();
  absl::StatusOr<std::vector<TimeBlockedFold>> folds =
      TimeBlockedFolds(d, AllIndices(d), TimeBlockOptions{.folds = 5});
  ASSERT_TRUE(folds.ok());
  for (int32_t period : {1, 2}) {
    int32_t previous_last = -1;
    size_t pieces = 0, smallest = d.size(), largest = 0;
    for (const TimeBlockedFold& f : *folds) {
      int32_t first = INT32_MAX, last = INT32_MIN;
      size_t n = 0;
      for (size_t i : f.test) {
        if (d.pieces[i].period != period) continue;
        first = std::min(first, d.pieces[i].frame);
        last = std::max(last, d.pieces[i].frame);
        ++n;
      }
      ASSERT_GT(n, 0u);
      EXPECT_GT(first, previous_last) << "period " << period;
      previous_last = last;
      pieces += n;
      smallest = std::min(smallest, n);
      largest = std::max(largest, n);
    }
    // Pieces of one frame stay together, so blocks differ by at most a frame's pieces.
    EXPECT_LE(largest - smallest, 20u) << "period " << period << ", " << pieces << " pieces";
  }
}

TEST(TimeBlockedFoldsTest, ASubsetAndAZeroGap) {
  const Dataset d = Timelines();
  std::vector<size_t> half;
  for (size_t i = 0; i < d.size(); i += 2) half.push_back(i);
  absl::StatusOr<std::vector<TimeBlockedFold>> folds =
      TimeBlockedFolds(d, half, TimeBlockOptions{.folds = 3, .gap_frames = 0});
  ASSERT_TRUE(folds.ok());
  size_t tested = 0;
  for (const TimeBlockedFold& f : *folds) {
    tested += f.test.size();
    for (size_t i : f.test) EXPECT_EQ(i % 2, 0u);
    for (size_t i : f.train) EXPECT_EQ(i % 2, 0u);
    EXPECT_EQ(f.test.size() + f.train.size() + f.dropped_by_gap + f.dropped_by_vehicle,
              half.size());
  }
  EXPECT_EQ(tested, half.size());
}

TEST(TimeBlockedFoldsTest, RefusesTooFewFramesOrFolds) {
  Dataset d;
  for (int i = 0; i < 6; ++i) {
    PieceInfo p;
    p.vehicle_id = i;
    p.frame = 100 + (i % 2);  // two distinct frames
    d.pieces.push_back(p);
  }
  EXPECT_FALSE(TimeBlockedFolds(d, AllIndices(d), TimeBlockOptions{.folds = 3}).ok());
  EXPECT_TRUE(TimeBlockedFolds(d, AllIndices(d), TimeBlockOptions{.folds = 2}).ok());
  EXPECT_FALSE(TimeBlockedFolds(d, AllIndices(d), TimeBlockOptions{.folds = 1}).ok());
}

}  // namespace
}  // namespace trajpred
