// Vehicle folds and the validation hold-out: whole egos only, every ego in exactly one fold,
// balanced, and the same partition for the same seed.
#include "model/training/vehicle_folds.h"

#include <map>
#include <set>
#include <tuple>

#include "gtest/gtest.h"
#include "model/training/synthetic_dataset.h"

namespace trajpred {
namespace {

using Ego = std::tuple<uint32_t, int32_t, int32_t>;

Ego EgoOf(const PieceInfo& p) { return {p.source, p.period, p.vehicle_id}; }

// 37 egos over two periods with uneven piece counts, so that balancing has work to do.
Dataset UnevenDataset() {
  Dataset d = SyntheticDataset(600, 4, 0.3, 37);
  for (size_t i = 0; i < d.size(); ++i) {
    d.pieces[i].period = i % 3 == 0 ? 2 : 1;
    if (i % 5 == 0) d.pieces[i].vehicle_id = 1;  // one ego with many pieces
  }
  return d;
}

std::vector<size_t> AllIndices(const Dataset& d) {
  std::vector<size_t> all(d.size());
  for (size_t i = 0; i < all.size(); ++i) all[i] = i;
  return all;
}

TEST(VehicleFoldsTest, FoldsAreVehicleDisjointAndCoverEveryVehicleOnce) {
  const Dataset d = UnevenDataset();
  const std::vector<size_t> all = AllIndices(d);
  for (int k : {2, 5, 10}) {
    absl::StatusOr<std::vector<int>> folds = VehicleFolds(d, all, k, 7);
    ASSERT_TRUE(folds.ok()) << folds.status();
    ASSERT_EQ(folds->size(), d.size());
    std::map<Ego, std::set<int>> folds_of_ego;
    std::vector<size_t> size(k, 0);
    for (size_t i = 0; i < d.size(); ++i) {
      ASSERT_GE((*folds)[i], 0);
      ASSERT_LT((*folds)[i], k);
      folds_of_ego[EgoOf(d.pieces[i])].insert((*folds)[i]);
      ++size[(*folds)[i]];
    }
    // Every ego of the dataset is in exactly one fold (and so held out exactly once).
    std::set<Ego> egos;
    for (const PieceInfo& p : d.pieces) egos.insert(EgoOf(p));
    EXPECT_EQ(folds_of_ego.size(), egos.size());
    for (const auto& [ego, in] : folds_of_ego) EXPECT_EQ(in.size(), 1u) << "k=" << k;
    for (int f = 0; f < k; ++f) EXPECT_GT(size[f], 0u) << "fold " << f << " of " << k;
  }
}

TEST(VehicleFoldsTest, SeededAndBalancedWhenEgosAreEven) {
  const Dataset d = SyntheticDataset(500, 1, 0.3, 50);  // 10 pieces per ego
  const std::vector<size_t> all = AllIndices(d);
  absl::StatusOr<std::vector<int>> a = VehicleFolds(d, all, 5, 3), b = VehicleFolds(d, all, 5, 3),
                                   c = VehicleFolds(d, all, 5, 4);
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  EXPECT_EQ(*a, *b);
  EXPECT_NE(*a, *c) << "the seed must matter";
  std::vector<int> size(5, 0);
  for (int f : *a) ++size[f];
  for (int s : size) EXPECT_EQ(s, 100);
}

TEST(VehicleFoldsTest, RefusesMoreFoldsThanEgos) {
  const Dataset d = SyntheticDataset(40, 1, 0.3, 4);
  EXPECT_FALSE(VehicleFolds(d, AllIndices(d), 5, 1).ok());
  EXPECT_FALSE(VehicleFolds(d, AllIndices(d), 1, 1).ok());
  EXPECT_TRUE(VehicleFolds(d, AllIndices(d), 4, 1).ok());
}

TEST(VehicleFoldsTest, HoldOutTakesWholeVehiclesOfTheGivenPiecesOnly) {
  const Dataset d = UnevenDataset();
  std::vector<size_t> some;
  for (size_t i = 0; i < d.size(); i += 2) some.push_back(i);
  absl::StatusOr<VehicleHoldOut> h = HoldOutVehicles(d, some, 0.2, 5);
  ASSERT_TRUE(h.ok()) << h.status();
  EXPECT_EQ(h->kept.size() + h->held_out.size(), some.size());
  EXPECT_GE(h->held_out.size(), static_cast<size_t>(0.2 * some.size()));
  std::set<Ego> kept, held;
  for (size_t i : h->kept) kept.insert(EgoOf(d.pieces[i]));
  for (size_t i : h->held_out) {
    EXPECT_EQ(i % 2, 0u);
    held.insert(EgoOf(d.pieces[i]));
  }
  for (const Ego& e : held) EXPECT_FALSE(kept.count(e)) << "an ego on both sides";
  EXPECT_FALSE(HoldOutVehicles(d, some, 0, 5).ok());
  EXPECT_FALSE(HoldOutVehicles(d, some, 1, 5).ok());
}

}  // namespace
}  // namespace trajpred
