// Seeded randomness that gives the same numbers on every platform: std::mt19937_64's sequence is
// fixed by the standard, but the standard distributions are not, so draws and shuffles are made
// here from the raw stream (dataset splits and cross-validation folds depend on it).
#ifndef TRAJPRED_UTIL_RANDOM_H_
#define TRAJPRED_UTIL_RANDOM_H_

#include <cstdint>
#include <random>
#include <utility>
#include <vector>

namespace trajpred {

// Uniform in [0, n) without the modulo bias; n must be > 0.
inline uint64_t UniformBelow(std::mt19937_64& rng, uint64_t n) {
  const uint64_t limit = UINT64_MAX - UINT64_MAX % n;
  uint64_t x;
  do {
    x = rng();
  } while (x >= limit);
  return x % n;
}

// Fisher–Yates, from the last element down.
template <typename T>
void Shuffle(std::vector<T>& v, std::mt19937_64& rng) {
  for (size_t i = v.size(); i > 1; --i) std::swap(v[i - 1], v[UniformBelow(rng, i)]);
}

}  // namespace trajpred

#endif  // TRAJPRED_UTIL_RANDOM_H_
