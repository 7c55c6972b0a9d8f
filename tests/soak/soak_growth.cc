#include "tests/soak/soak_growth.h"

#include <algorithm>
#include <cmath>
#include <functional>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace trajpred::soak {
namespace {

// The median of field(samples[from..to)), the lower middle one for an even count.
int64_t Median(absl::Span<const ProcStats> samples, size_t from, size_t to,
               const std::function<int64_t(const ProcStats&)>& field) {
  std::vector<int64_t> v;
  for (size_t i = from; i < to; ++i) v.push_back(field(samples[i]));
  std::nth_element(v.begin(), v.begin() + (v.size() - 1) / 2, v.end());
  return v[(v.size() - 1) / 2];
}

}  // namespace

absl::StatusOr<std::vector<GrowthCheck>> CheckGrowth(absl::Span<const ProcStats> samples,
                                                     const GrowthBounds& bounds) {
  const size_t n = samples.size();
  if (n < kMinGrowthSamples) {
    return absl::FailedPreconditionError(
        absl::StrCat("the growth rule needs at least ", kMinGrowthSamples, " samples, got ", n));
  }
  struct Resource {
    const char* name;
    std::function<int64_t(const ProcStats&)> field;
    std::function<int64_t(int64_t early)> allowed;
  };
  const Resource resources[] = {
      {"RSS kB", [](const ProcStats& s) { return s.rss_kb; },
       [&](int64_t early) {
         return std::max(
             bounds.rss_kb,
             static_cast<int64_t>(std::llround(bounds.rss_fraction * static_cast<double>(early))));
       }},
      {"fds", [](const ProcStats& s) { return s.fds; }, [&](int64_t) { return bounds.fds; }},
      {"threads", [](const ProcStats& s) { return s.threads; },
       [&](int64_t) { return bounds.threads; }}};
  std::vector<GrowthCheck> checks;
  for (const Resource& r : resources) {
    GrowthCheck c;
    c.resource = r.name;
    c.early = Median(samples, n / 4, n / 2, r.field);
    c.late = Median(samples, n - n / 4, n, r.field);
    c.allowed = r.allowed(c.early);
    c.ok = c.late - c.early <= c.allowed;
    checks.push_back(c);
  }
  return checks;
}

}  // namespace trajpred::soak
