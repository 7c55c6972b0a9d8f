// mutex_bench: what Abseil's deadlock detection costs a lock with the Abseil the build links
// (Debian's keeps it on). Prints ns per nested lock pair and per lock of a new Mutex, with
// detection on (the library's default) and off (what trajpred-server sets).
#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include "absl/synchronization/mutex.h"
#include "util/flags.h"

namespace {

void Measure(const char* mode) {
  using Clock = std::chrono::steady_clock;
  constexpr int kPairs = 1000000;
  constexpr int kNew = 100000;
  absl::Mutex a, b;
  const Clock::time_point t0 = Clock::now();
  for (int i = 0; i < kPairs; ++i) {
    a.Lock();
    b.Lock();
    b.Unlock();
    a.Unlock();
  }
  const Clock::time_point t1 = Clock::now();
  for (int i = 0; i < kNew; ++i) {
    absl::Mutex m;
    m.Lock();
    m.Unlock();
  }
  const Clock::time_point t2 = Clock::now();
  std::printf("deadlock detection %-3s: nested lock pair %6.1f ns, lock of a new Mutex %6.1f ns\n",
              mode, std::chrono::duration<double, std::nano>(t1 - t0).count() / kPairs,
              std::chrono::duration<double, std::nano>(t2 - t1).count() / kNew);
}

}  // namespace

int main(int argc, char** argv) {
  const std::vector<std::string> positionals = trajpred::ParseFlagsOrExit(
      argc, argv, "mutex_bench",
      "usage: mutex_bench\nWhat Abseil's deadlock detection costs a lock: ns per nested lock "
      "pair and per lock of a new Mutex, detection on and off (docs/BENCHMARKS.md).");
  if (!positionals.empty()) {
    return trajpred::UsageError("mutex_bench", "takes no arguments, got '" + positionals[0] + "'");
  }
  Measure("on");
  absl::SetMutexDeadlockDetectionMode(absl::OnDeadlockCycle::kIgnore);
  Measure("off");
  return 0;
}
