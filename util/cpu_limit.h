// How many CPUs this process may use: the cgroup CPU quota a container runtime sets (Kubernetes'
// CPU limit, `docker run --cpus`), which std::thread::hardware_concurrency() does not see.
#ifndef TRAJPRED_UTIL_CPU_LIMIT_H_
#define TRAJPRED_UTIL_CPU_LIMIT_H_

#include <optional>

#include "absl/strings/string_view.h"

namespace trajpred {

// The CPU quota (quota / period, e.g. 1.5) of the cgroup described by `proc_self_cgroup` (the
// text of /proc/self/cgroup) under the cgroup mount `cgroup_root`, or nullopt when there is none.
// cgroup v2 reads cpu.max of the process's cgroup and each ancestor (the smallest applies); v1
// reads cpu/cpu.cfs_quota_us and cpu.cfs_period_us. Where the process's cgroup path is not
// under the mount (a container's cgroup namespace shows the host's path), the mount's own
// files are read. Unreadable or malformed files count as no quota.
std::optional<double> CgroupCpuQuota(absl::string_view cgroup_root,
                                     absl::string_view proc_self_cgroup);

// Threads to run CPU-bound work on: the cores this process may run on (its CPU affinity), fewer
// when its cgroup quota (read from /sys/fs/cgroup and /proc/self/cgroup) allows fewer, rounded up; at least 1.
int UsableCpus();

}  // namespace trajpred

#endif  // TRAJPRED_UTIL_CPU_LIMIT_H_
