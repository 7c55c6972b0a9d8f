#include "model/dataset/split.h"

#include <gtest/gtest.h>

#include <map>
#include <set>
#include <tuple>

namespace trajpred {
namespace {

// 40 egos of 10–49 pieces each, over two sources and two periods (vehicle ids repeat).
std::vector<PieceInfo> Pieces() {
  std::vector<PieceInfo> pieces;
  for (int e = 0; e < 40; ++e) {
    for (int k = 0; k < 10 + e; ++k) {
      PieceInfo p;
      p.source = e % 2;
      p.period = (e / 2) % 2;
      p.vehicle_id = e / 4;
      p.frame = k;
      pieces.push_back(p);
    }
  }
  return pieces;
}

size_t Tests(const std::vector<PieceInfo>& pieces) {
  size_t n = 0;
  for (const PieceInfo& p : pieces) n += p.split == Split::kTest;
  return n;
}

TEST(SplitTest, RandomSplitIs70To30AndSeeded) {
  std::vector<PieceInfo> a = Pieces(), b = Pieces(), c = Pieces();
  const size_t n = a.size();  // 1180
  AssignSplit(SplitMode::kRandom, 5, 0.3, &a);
  AssignSplit(SplitMode::kRandom, 5, 0.3, &b);
  AssignSplit(SplitMode::kRandom, 6, 0.3, &c);
  EXPECT_EQ(Tests(a), 354u);  // round(0.3 × 1180)
  EXPECT_EQ(n - Tests(a), 826u);
  int same = 0, differ = 0;
  for (size_t i = 0; i < n; ++i) {
    same += a[i].split == b[i].split;
    differ += a[i].split != c[i].split;
  }
  EXPECT_EQ(same, static_cast<int>(n));
  EXPECT_GT(differ, 100);
}

TEST(SplitTest, RandomSplitIsStableAcrossPlatforms) {
  // mt19937_64 is fixed by the standard and the shuffle is ours, so a seed names one split
  // everywhere: these are the first test pieces of seed 1, recorded when the split was written.
  std::vector<PieceInfo> a = Pieces();
  AssignSplit(SplitMode::kRandom, 1, 0.3, &a);
  std::vector<size_t> first_tests;
  for (size_t i = 0; i < a.size() && first_tests.size() < 8; ++i) {
    if (a[i].split == Split::kTest) first_tests.push_back(i);
  }
  EXPECT_EQ(first_tests, (std::vector<size_t>{0, 1, 3, 4, 12, 15, 17, 24}));
}

TEST(SplitTest, VehicleSplitKeepsEachEgoOnOneSide) {
  std::vector<PieceInfo> a = Pieces();
  AssignSplit(SplitMode::kVehicle, 3, 0.3, &a);
  std::map<std::tuple<uint32_t, int32_t, int32_t>, std::set<Split>> sides;
  for (const PieceInfo& p : a) sides[{p.source, p.period, p.vehicle_id}].insert(p.split);
  EXPECT_EQ(sides.size(), 40u);  // (source, period, id) tells the repeated ids apart
  int test_egos = 0;
  for (const auto& [key, s] : sides) {
    EXPECT_EQ(s.size(), 1u);
    test_egos += s.count(Split::kTest);
  }
  EXPECT_GT(test_egos, 0);
  EXPECT_LT(test_egos, 40);
  // At least 30 %, overshooting by less than one ego's pieces (at most 49).
  EXPECT_GE(Tests(a), 354u);
  EXPECT_LT(Tests(a), 354u + 49);
}

TEST(SplitTest, ZeroAndFullTestFractions) {
  std::vector<PieceInfo> a = Pieces();
  AssignSplit(SplitMode::kRandom, 1, 0, &a);
  EXPECT_EQ(Tests(a), 0u);
  AssignSplit(SplitMode::kVehicle, 1, 1, &a);
  EXPECT_EQ(Tests(a), a.size());
  std::vector<PieceInfo> empty;
  AssignSplit(SplitMode::kVehicle, 1, 0.3, &empty);
  AssignSplit(SplitMode::kRandom, 1, 0.3, &empty);
  EXPECT_TRUE(empty.empty());
}

}  // namespace
}  // namespace trajpred
