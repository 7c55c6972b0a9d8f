#include "model/dataset/split.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <random>
#include <set>
#include <tuple>

#include "util/random.h"

namespace trajpred {

void AssignSplit(SplitMode mode, uint64_t seed, double test_fraction,
                 std::vector<PieceInfo>* pieces) {
  std::mt19937_64 rng(seed);
  const size_t n = pieces->size();
  const size_t target = static_cast<size_t>(std::llround(test_fraction * static_cast<double>(n)));
  for (PieceInfo& p : *pieces) p.split = Split::kTrain;
  if (mode == SplitMode::kRandom) {
    std::vector<size_t> order(n);
    for (size_t i = 0; i < n; ++i) order[i] = i;
    Shuffle(order, rng);
    for (size_t i = 0; i < target && i < n; ++i) (*pieces)[order[i]].split = Split::kTest;
    return;
  }
  using Key = std::tuple<uint32_t, int32_t, int32_t>;
  auto key = [](const PieceInfo& p) { return Key{p.source, p.period, p.vehicle_id}; };
  std::map<Key, size_t> pieces_of;  // ordered, so the shuffle starts from a fixed order
  for (const PieceInfo& p : *pieces) ++pieces_of[key(p)];
  std::vector<Key> egos;
  for (const auto& [k, count] : pieces_of) egos.push_back(k);
  Shuffle(egos, rng);
  std::set<Key> test;
  size_t in_test = 0;
  for (const Key& k : egos) {
    if (in_test >= target) break;
    in_test += pieces_of[k];
    test.insert(k);
  }
  for (PieceInfo& p : *pieces) {
    if (test.count(key(p))) p.split = Split::kTest;
  }
}

}  // namespace trajpred
