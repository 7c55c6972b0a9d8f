// The soak's leak rule: the server's RSS, open fds and threads, sampled through the run, must
// not grow from the second quarter of the samples (the first quarter is warm-up: thread pools,
// allocator arenas and caches filling) to the last quarter by more than a bound. Medians, so a
// single sample taken while a burst of connections is open does not decide.
#ifndef TRAJPRED_TESTS_SOAK_SOAK_GROWTH_H_
#define TRAJPRED_TESTS_SOAK_SOAK_GROWTH_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/types/span.h"
#include "tests/soak/soak_proc_stats.h"

namespace trajpred::soak {

// How much the late median may exceed the early one. RSS: the larger of a fraction of the early
// median and a fixed amount.
struct GrowthBounds {
  double rss_fraction = 0.10;
  int64_t rss_kb = 20 * 1024;
  int64_t fds = 16;
  int64_t threads = 8;
};

// One resource's verdict.
struct GrowthCheck {
  std::string resource;  // "RSS kB", "fds", "threads"
  int64_t early = 0;     // median of the second quarter of the samples
  int64_t late = 0;      // median of the last quarter
  int64_t allowed = 0;   // the most `late - early` may be
  bool ok = true;
};

// Fewer samples than this cannot give each quarter two samples.
inline constexpr int kMinGrowthSamples = 8;

// The three checks, in the order RSS, fds, threads. FailedPrecondition when there are fewer than
// kMinGrowthSamples samples.
absl::StatusOr<std::vector<GrowthCheck>> CheckGrowth(absl::Span<const ProcStats> samples,
                                                     const GrowthBounds& bounds);

}  // namespace trajpred::soak

#endif  // TRAJPRED_TESTS_SOAK_SOAK_GROWTH_H_
