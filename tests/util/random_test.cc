#include "util/random.h"

#include <algorithm>
#include <array>
#include <cstdint>
#include <numeric>
#include <random>
#include <set>
#include <vector>

#include "gtest/gtest.h"

namespace trajpred {
namespace {

TEST(UniformBelowTest, StaysBelowN) {
  std::mt19937_64 rng(3);
  for (uint64_t n : {uint64_t{1}, uint64_t{2}, uint64_t{3}, uint64_t{7}, uint64_t{1000},
                     (uint64_t{1} << 63) + 1, UINT64_MAX}) {
    for (int i = 0; i < 1000; ++i) ASSERT_LT(UniformBelow(rng, n), n) << n;
  }
}

TEST(UniformBelowTest, RejectsTheDrawsThatWouldBiasIt) {
  // For n = 2^63 + 1 the unbiased range is [0, n): a raw draw at or above n is drawn again, and
  // one below it is the result.
  const uint64_t n = (uint64_t{1} << 63) + 1;
  std::mt19937_64 rng(17), raw(17);
  int redrawn = 0;
  for (int i = 0; i < 200; ++i) {
    uint64_t x = raw();
    while (x >= n) x = raw(), ++redrawn;
    ASSERT_EQ(UniformBelow(rng, n), x) << i;
  }
  EXPECT_GT(redrawn, 50);  // about one draw in two is redrawn
}

TEST(UniformBelowTest, IsUniform) {
  std::mt19937_64 rng(7);
  std::array<int, 3> counts = {};
  for (int i = 0; i < 30'000; ++i) ++counts[UniformBelow(rng, 3)];
  for (int c : counts) EXPECT_NEAR(c, 10'000, 400);
}

TEST(ShuffleTest, IsASeededPermutation) {
  std::vector<int> base(50);
  std::iota(base.begin(), base.end(), 0);
  std::vector<int> a = base, b = base;
  std::mt19937_64 ra(42), rb(42);
  Shuffle(a, ra);
  Shuffle(b, rb);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, base);
  std::vector<int> sorted = a;
  std::sort(sorted.begin(), sorted.end());
  EXPECT_EQ(sorted, base);
  // Over seeds, every element reaches the front.
  std::set<int> front;
  for (uint64_t seed = 0; seed < 1000; ++seed) {
    std::vector<int> v = base;
    std::mt19937_64 rng(seed);
    Shuffle(v, rng);
    front.insert(v[0]);
  }
  EXPECT_EQ(front.size(), base.size());
  std::vector<int> none, one = {9};
  std::mt19937_64 rng(1);
  Shuffle(none, rng);
  Shuffle(one, rng);
  EXPECT_EQ(one, std::vector<int>{9});
}

}  // namespace
}  // namespace trajpred
