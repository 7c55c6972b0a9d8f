// The real trajpred-server binary as a child process of the soak: started with posix_spawn, its
// output in a log file, its ports read from --port_file, signalled and waited for, and looked at
// through /proc.
#ifndef TRAJPRED_BENCH_SOAK_SERVER_H_
#define TRAJPRED_BENCH_SOAK_SERVER_H_

#include <sys/types.h>

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "bench/soak_growth.h"

namespace trajpred::soak {

class ChildServer {
 public:
  // Runs `binary` with `args` plus --port_file=DIR/ports, stdout and stderr to `log_path`, and
  // waits up to `timeout` for the port file. Errors name the binary; when the server exited at
  // start, the message says with which code (its log has the reason).
  static absl::StatusOr<std::unique_ptr<ChildServer>> Start(const std::string& binary,
                                                            std::vector<std::string> args,
                                                            const std::string& dir,
                                                            const std::string& log_path,
                                                            absl::Duration timeout);
  ~ChildServer();  // SIGKILL and reap, if it still runs
  ChildServer(const ChildServer&) = delete;
  ChildServer& operator=(const ChildServer&) = delete;

  pid_t pid() const { return pid_; }
  int port() const { return port_; }
  int metrics_port() const { return metrics_port_; }

  void Signal(int sig) const;
  // Waits up to `timeout` for the exit and returns the exit code; DeadlineExceeded if it still
  // runs, Internal if a signal killed it.
  absl::StatusOr<int> Wait(absl::Duration timeout);

 private:
  ChildServer() = default;
  pid_t pid_ = -1;
  int port_ = 0;
  int metrics_port_ = 0;
};

// VmRSS and Threads of /proc/PID/status and the entries of /proc/PID/fd.
absl::StatusOr<ProcStats> ReadProcStats(pid_t pid);

}  // namespace trajpred::soak

#endif  // TRAJPRED_BENCH_SOAK_SERVER_H_
