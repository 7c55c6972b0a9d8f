// What /proc says about the soak's server at one instant: the samples its leak rule
// (soak_growth.h) reads.
#ifndef TRAJPRED_TESTS_SOAK_SOAK_PROC_STATS_H_
#define TRAJPRED_TESTS_SOAK_SOAK_PROC_STATS_H_

#include <sys/types.h>

#include <cstdint>

#include "absl/status/statusor.h"

namespace trajpred::soak {

struct ProcStats {
  int64_t rss_kb = 0;  // VmRSS
  int64_t fds = 0;     // entries of /proc/PID/fd
  int64_t threads = 0;
};

// VmRSS and Threads of /proc/PID/status and the entries of /proc/PID/fd.
absl::StatusOr<ProcStats> ReadProcStats(pid_t pid);

}  // namespace trajpred::soak

#endif  // TRAJPRED_TESTS_SOAK_SOAK_PROC_STATS_H_
