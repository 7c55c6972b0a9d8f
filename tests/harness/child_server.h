// The real trajpred-server binary as a child process, for the tests and the soak: run with its
// flags plus --port_file, ready once the server has written that file (it does when it serves),
// its stdout and stderr in a log file, stopped by a signal and waited for within a bound. Also a
// run to the exit, for a server that must refuse its command line.
#ifndef TRAJPRED_TESTS_HARNESS_CHILD_SERVER_H_
#define TRAJPRED_TESTS_HARNESS_CHILD_SERVER_H_

#include <sys/types.h>

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/time/time.h"

namespace trajpred::testing {

class ChildServer {
 public:
  struct Options {
    std::string binary;             // the trajpred-server to run
    std::vector<std::string> args;  // its flags; --port_file=DIR/ports is added
    std::string dir;                // an existing directory for the port file
    std::string log_path;           // the server's stdout and stderr; default DIR/server.log
    int max_fds = 0;  // > 0: the server runs with this file descriptor limit, soft and hard
    absl::Duration start_timeout = absl::Seconds(20);
  };

  // Runs the server and waits until it has written its port file. Errors name the binary:
  // FailedPrecondition when it cannot be run or exits at start (with its exit code or signal),
  // DeadlineExceeded when no port file came within start_timeout (the server is then killed);
  // both end with the last lines of its log, which say why.
  static absl::StatusOr<std::unique_ptr<ChildServer>> Start(Options options);
  ~ChildServer();  // SIGKILL and reap, if it still runs
  ChildServer(const ChildServer&) = delete;
  ChildServer& operator=(const ChildServer&) = delete;

  pid_t pid() const { return pid_; }
  // The ports the server wrote; 0 for a listener that is off or on a unix: socket.
  int port() const { return port_; }
  int metrics_port() const { return metrics_port_; }
  const std::string& log_path() const { return log_path_; }
  // What the server wrote to its log so far.
  std::string Log() const;

  void Signal(int sig) const;
  // Waits up to `timeout` for the exit and returns the exit code: DeadlineExceeded while it still
  // runs, Internal if a signal killed it, FailedPrecondition if it was already reaped.
  absl::StatusOr<int> Wait(absl::Duration timeout);
  // SIGTERM (the server drains), then Wait(timeout).
  absl::StatusOr<int> Stop(absl::Duration timeout);

 private:
  ChildServer() = default;
  pid_t pid_ = -1;
  int port_ = 0;
  int metrics_port_ = 0;
  std::string log_path_;
};

// A finished run: its exit code and what it printed, stdout and stderr interleaved.
struct ProcessExit {
  int code = 0;
  std::string output;
};

// Runs `binary` with `args` to its exit. FailedPrecondition when it cannot be run, Internal when
// a signal killed it, DeadlineExceeded (it is killed) when it still runs after `timeout`; each
// message ends with what it printed.
absl::StatusOr<ProcessExit> RunToExit(const std::string& binary,
                                      const std::vector<std::string>& args, absl::Duration timeout);

}  // namespace trajpred::testing

#endif  // TRAJPRED_TESTS_HARNESS_CHILD_SERVER_H_
