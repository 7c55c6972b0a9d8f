#include "tests/harness/child_server.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/time/clock.h"

namespace trajpred::testing {
namespace {

absl::Status CannotRun(const std::string& binary, absl::string_view what) {
  return absl::FailedPreconditionError(
      absl::StrCat("cannot run the server ", binary, ": ", what, std::strerror(errno)));
}

// Runs argv[0] with stdout and stderr on `out_fd`; the child's pid, or -1 with errno set. Only
// async-signal-safe calls between fork and exec: the caller may have threads (gRPC's, the
// soak's). An exec that fails exits 127, which the caller sees as an exit at start.
pid_t Spawn(std::vector<std::string> argv, int out_fd, int max_fds) {
  std::vector<char*> cargv;
  for (std::string& a : argv) cargv.push_back(a.data());
  cargv.push_back(nullptr);
  const rlimit limit{static_cast<rlim_t>(max_fds), static_cast<rlim_t>(max_fds)};
  const pid_t pid = fork();
  if (pid == 0) {
    if (dup2(out_fd, 1) < 0 || dup2(out_fd, 2) < 0) _exit(126);
    if (max_fds > 0 && setrlimit(RLIMIT_NOFILE, &limit) != 0) _exit(126);
    execv(cargv[0], cargv.data());
    _exit(127);
  }
  return pid;
}

// The wait status of `pid` once it has exited; DeadlineExceeded if it still runs at `until`.
absl::StatusOr<int> ReapBy(pid_t pid, absl::Time until) {
  while (true) {
    int status = 0;
    const pid_t reaped = waitpid(pid, &status, WNOHANG);
    if (reaped == pid) return status;
    if (reaped < 0 && errno != EINTR) {
      return absl::InternalError(absl::StrCat("waitpid ", pid, ": ", std::strerror(errno)));
    }
    if (absl::Now() >= until) return absl::DeadlineExceededError("still runs");
    absl::SleepFor(absl::Milliseconds(10));
  }
}

// "code N" or "signal N".
std::string HowItEnded(int status) {
  return WIFEXITED(status) ? absl::StrCat("code ", WEXITSTATUS(status))
                           : absl::StrCat("signal ", WTERMSIG(status));
}

std::string ReadLog(const std::string& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// "its log (PATH) ends:" and the last lines of it, which say why a server did not start.
std::string LogTail(const std::string& path) {
  constexpr size_t kLines = 20;
  const std::string log = ReadLog(path);
  std::vector<absl::string_view> lines = absl::StrSplit(log, '\n', absl::SkipEmpty());
  if (lines.size() > kLines) lines.erase(lines.begin(), lines.end() - kLines);
  return absl::StrCat("its log (", path, ") ends:\n", absl::StrJoin(lines, "\n"));
}

}  // namespace

absl::StatusOr<std::unique_ptr<ChildServer>> ChildServer::Start(Options options) {
  if (access(options.binary.c_str(), X_OK) != 0) return CannotRun(options.binary, "");
  const std::string port_file = options.dir + "/ports";
  std::error_code ignored;
  std::filesystem::remove(port_file, ignored);
  std::unique_ptr<ChildServer> child(new ChildServer());
  child->log_path_ = options.log_path.empty() ? options.dir + "/server.log" : options.log_path;
  const int log_fd = open(child->log_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (log_fd < 0) return CannotRun(options.binary, absl::StrCat(child->log_path_, ": "));
  std::vector<std::string> argv = {options.binary};
  argv.insert(argv.end(), options.args.begin(), options.args.end());
  argv.push_back("--port_file=" + port_file);
  child->pid_ = Spawn(std::move(argv), log_fd, options.max_fds);
  const int spawn_errno = errno;
  close(log_fd);
  if (child->pid_ < 0) {
    errno = spawn_errno;
    return CannotRun(options.binary, "fork: ");
  }
  const absl::Time until = absl::Now() + options.start_timeout;
  while (true) {
    // The server writes the file through a rename: once it exists, it is whole.
    std::ifstream in(port_file);
    if (in >> child->port_ >> child->metrics_port_) return child;
    absl::StatusOr<int> status = ReapBy(child->pid_, absl::Now());
    if (!status.ok() && !absl::IsDeadlineExceeded(status.status())) return status.status();
    if (status.ok()) {
      child->pid_ = -1;
      return absl::FailedPreconditionError(absl::StrCat("the server ", options.binary,
                                                        " exited at start (", HowItEnded(*status),
                                                        "); ", LogTail(child->log_path_)));
    }
    if (absl::Now() >= until) break;
    absl::SleepFor(absl::Milliseconds(20));
  }
  return absl::DeadlineExceededError(
      absl::StrCat("the server ", options.binary, " wrote no port file in ",
                   absl::FormatDuration(options.start_timeout), "; ", LogTail(child->log_path_)));
}

ChildServer::~ChildServer() {
  if (pid_ > 0) {
    kill(pid_, SIGKILL);
    waitpid(pid_, nullptr, 0);
  }
}

std::string ChildServer::Log() const { return ReadLog(log_path_); }

void ChildServer::Signal(int sig) const {
  if (pid_ > 0) kill(pid_, sig);
}

absl::StatusOr<int> ChildServer::Wait(absl::Duration timeout) {
  if (pid_ <= 0) return absl::FailedPreconditionError("the server was already reaped");
  absl::StatusOr<int> status = ReapBy(pid_, absl::Now() + timeout);
  if (absl::IsDeadlineExceeded(status.status())) {
    return absl::DeadlineExceededError(
        absl::StrCat("the server still runs after ", absl::FormatDuration(timeout)));
  }
  if (!status.ok()) return status.status();
  pid_ = -1;
  if (WIFEXITED(*status)) return WEXITSTATUS(*status);
  return absl::InternalError(absl::StrCat("the server was killed by signal ", WTERMSIG(*status)));
}

absl::StatusOr<int> ChildServer::Stop(absl::Duration timeout) {
  Signal(SIGTERM);
  return Wait(timeout);
}

absl::StatusOr<ProcessExit> RunToExit(const std::string& binary,
                                      const std::vector<std::string>& args,
                                      absl::Duration timeout) {
  if (access(binary.c_str(), X_OK) != 0) return CannotRun(binary, "");
  int pipe_fds[2];
  if (pipe2(pipe_fds, O_CLOEXEC) != 0) return CannotRun(binary, "pipe: ");
  std::vector<std::string> argv = {binary};
  argv.insert(argv.end(), args.begin(), args.end());
  const pid_t pid = Spawn(std::move(argv), pipe_fds[1], /*max_fds=*/0);
  const int spawn_errno = errno;
  close(pipe_fds[1]);
  if (pid < 0) {
    close(pipe_fds[0]);
    errno = spawn_errno;
    return CannotRun(binary, "fork: ");
  }
  const absl::Time until = absl::Now() + timeout;
  ProcessExit run;
  char buf[4096];
  // Read to the end of its output (it exited, or closed both), within the bound.
  for (absl::Duration left = timeout; left > absl::ZeroDuration(); left = until - absl::Now()) {
    pollfd readable{pipe_fds[0], POLLIN, 0};
    const int ms = static_cast<int>(std::ceil(absl::ToDoubleMilliseconds(left)));
    if (poll(&readable, 1, ms) <= 0) continue;
    const ssize_t n = read(pipe_fds[0], buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    run.output.append(buf, static_cast<size_t>(n));
  }
  close(pipe_fds[0]);
  absl::StatusOr<int> status = ReapBy(pid, until);
  if (absl::IsDeadlineExceeded(status.status())) {
    kill(pid, SIGKILL);
    waitpid(pid, nullptr, 0);
    return absl::DeadlineExceededError(absl::StrCat(
        binary, " still ran after ", absl::FormatDuration(timeout), "; it printed:\n", run.output));
  }
  if (!status.ok()) return status.status();
  if (!WIFEXITED(*status)) {
    return absl::InternalError(absl::StrCat(binary, " was killed by signal ", WTERMSIG(*status),
                                            "; it printed:\n", run.output));
  }
  run.code = WEXITSTATUS(*status);
  return run;
}

}  // namespace trajpred::testing
