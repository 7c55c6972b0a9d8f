#include "util/cpu_limit.h"

#include <sched.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_split.h"
#include "util/file_io.h"

namespace trajpred {
namespace {

// Small pseudo-files only: a quota file is a line.
constexpr int64_t kMaxCgroupFileBytes = 4096;

std::optional<std::string> ReadSmallFile(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFileBytes(path, kMaxCgroupFileBytes);
  if (!text.ok()) return std::nullopt;
  return std::string(absl::StripAsciiWhitespace(*text));
}

// cpu.max: "max 100000" (no quota) or "<quota> <period>" in microseconds.
std::optional<double> ReadCpuMax(const std::string& dir) {
  std::optional<std::string> text = ReadSmallFile(dir + "/cpu.max");
  if (!text.has_value()) return std::nullopt;
  std::vector<absl::string_view> fields = absl::StrSplit(*text, ' ', absl::SkipEmpty());
  double quota = 0, period = 0;
  if (fields.size() != 2 || !absl::SimpleAtod(fields[0], &quota) ||
      !absl::SimpleAtod(fields[1], &period) || quota <= 0 || period <= 0) {
    return std::nullopt;
  }
  return quota / period;
}

std::optional<double> ReadCfsQuota(const std::string& dir) {
  std::optional<std::string> quota_text = ReadSmallFile(dir + "/cpu.cfs_quota_us");
  std::optional<std::string> period_text = ReadSmallFile(dir + "/cpu.cfs_period_us");
  double quota = 0, period = 0;
  if (!quota_text || !period_text || !absl::SimpleAtod(*quota_text, &quota) ||
      !absl::SimpleAtod(*period_text, &period) || quota <= 0 || period <= 0) {
    return std::nullopt;  // -1: no quota
  }
  return quota / period;
}

std::optional<double> Smaller(std::optional<double> a, std::optional<double> b) {
  if (!a) return b;
  if (!b) return a;
  return std::min(*a, *b);
}

}  // namespace

std::optional<double> CgroupCpuQuota(absl::string_view cgroup_root,
                                     absl::string_view proc_self_cgroup) {
  const std::string root(cgroup_root);
  std::optional<double> quota;
  for (absl::string_view line : absl::StrSplit(proc_self_cgroup, '\n', absl::SkipEmpty())) {
    // "hierarchy-id:controllers:path"; v2 is "0::path".
    std::vector<absl::string_view> fields = absl::StrSplit(line, absl::MaxSplits(':', 2));
    if (fields.size() != 3) continue;
    std::string path(absl::StripSuffix(fields[2], "/"));
    if (fields[0] == "0" && fields[1].empty()) {
      // The process's cgroup and its ancestors, then the mount itself.
      for (;;) {
        quota = Smaller(quota, ReadCpuMax(root + path));
        if (path.empty()) break;
        path.resize(path.rfind('/'));
      }
    } else {
      std::vector<absl::string_view> controllers = absl::StrSplit(fields[1], ',');
      if (std::find(controllers.begin(), controllers.end(), "cpu") == controllers.end()) continue;
      quota = Smaller(quota, ReadCfsQuota(root + "/cpu" + path));
      quota = Smaller(quota, ReadCfsQuota(root + "/cpu"));
    }
  }
  return quota;
}

int UsableCpus() {
  // The CPUs this process may be scheduled on (`taskset`, `docker run --cpuset-cpus`), else
  // every online one.
  cpu_set_t affinity;
  const int cores = sched_getaffinity(0, sizeof(affinity), &affinity) == 0
                        ? std::max(1, CPU_COUNT(&affinity))
                        : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  std::optional<std::string> self = ReadSmallFile("/proc/self/cgroup");
  if (!self.has_value()) return cores;
  std::optional<double> quota = CgroupCpuQuota("/sys/fs/cgroup", *self);
  if (!quota.has_value()) return cores;
  return std::clamp(static_cast<int>(std::ceil(*quota - 1e-9)), 1, cores);
}

}  // namespace trajpred
