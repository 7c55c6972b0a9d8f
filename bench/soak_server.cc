#include "bench/soak_server.h"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "absl/status/status.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"

extern char** environ;

namespace trajpred::soak {

absl::StatusOr<std::unique_ptr<ChildServer>> ChildServer::Start(const std::string& binary,
                                                                std::vector<std::string> args,
                                                                const std::string& dir,
                                                                const std::string& log_path,
                                                                absl::Duration timeout) {
  const std::string port_file = dir + "/ports";
  std::filesystem::remove(port_file);
  std::vector<std::string> argv = {binary};
  argv.insert(argv.end(), args.begin(), args.end());
  argv.push_back("--port_file=" + port_file);
  std::vector<char*> cargv;
  for (std::string& a : argv) cargv.push_back(a.data());
  cargv.push_back(nullptr);

  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                   0644);
  posix_spawn_file_actions_adddup2(&actions, 1, 2);
  std::unique_ptr<ChildServer> child(new ChildServer());
  const int err =
      posix_spawn(&child->pid_, binary.c_str(), &actions, nullptr, cargv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (err != 0) {
    child->pid_ = -1;
    return absl::FailedPreconditionError(
        absl::StrCat("cannot run the server ", binary, ": ", std::strerror(err)));
  }
  const absl::Time until = absl::Now() + timeout;
  while (absl::Now() < until) {
    std::ifstream in(port_file);
    if (in >> child->port_ >> child->metrics_port_) return child;
    int status = 0;
    if (waitpid(child->pid_, &status, WNOHANG) == child->pid_) {
      child->pid_ = -1;
      return absl::FailedPreconditionError(
          absl::StrCat("the server ", binary, " exited at start (",
                       WIFEXITED(status) ? absl::StrCat("code ", WEXITSTATUS(status))
                                         : absl::StrCat("signal ", WTERMSIG(status)),
                       "); its log is ", log_path));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return absl::DeadlineExceededError(absl::StrCat("the server ", binary, " wrote no port file in ",
                                                  absl::FormatDuration(timeout), "; its log is ",
                                                  log_path));
}

ChildServer::~ChildServer() {
  if (pid_ > 0) {
    kill(pid_, SIGKILL);
    waitpid(pid_, nullptr, 0);
  }
}

void ChildServer::Signal(int sig) const {
  if (pid_ > 0) kill(pid_, sig);
}

absl::StatusOr<int> ChildServer::Wait(absl::Duration timeout) {
  const absl::Time until = absl::Now() + timeout;
  while (pid_ > 0) {
    int status = 0;
    if (waitpid(pid_, &status, WNOHANG) == pid_) {
      pid_ = -1;
      if (WIFEXITED(status)) return WEXITSTATUS(status);
      return absl::InternalError(
          absl::StrCat("the server was killed by signal ", WTERMSIG(status)));
    }
    if (absl::Now() >= until) {
      return absl::DeadlineExceededError(
          absl::StrCat("the server still runs after ", absl::FormatDuration(timeout)));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return absl::FailedPreconditionError("the server was already reaped");
}

absl::StatusOr<ProcStats> ReadProcStats(pid_t pid) {
  const std::string proc = absl::StrCat("/proc/", pid);
  // /proc files have no size to read by (ReadFileBytes reads st_size bytes).
  std::ifstream in(proc + "/status");
  if (!in) return absl::NotFoundError(absl::StrCat("cannot read ", proc, "/status"));
  std::stringstream text;
  text << in.rdbuf();
  const std::string status = text.str();
  ProcStats stats;
  bool rss = false;
  bool threads = false;
  for (absl::string_view line : absl::StrSplit(status, '\n')) {
    absl::string_view value = line;
    if (absl::ConsumePrefix(&value, "VmRSS:")) {
      value = absl::StripSuffix(absl::StripAsciiWhitespace(value), "kB");
      rss = absl::SimpleAtoi(absl::StripAsciiWhitespace(value), &stats.rss_kb);
    } else if (absl::ConsumePrefix(&value, "Threads:")) {
      threads = absl::SimpleAtoi(absl::StripAsciiWhitespace(value), &stats.threads);
    }
  }
  if (!rss || !threads) {
    return absl::InternalError(absl::StrCat(proc, "/status has no VmRSS or Threads line"));
  }
  std::error_code ec;
  for (auto it = std::filesystem::directory_iterator(proc + "/fd", ec);
       !ec && it != std::filesystem::directory_iterator(); it.increment(ec)) {
    stats.fds++;
  }
  if (ec) return absl::InternalError(absl::StrCat("cannot list ", proc, "/fd: ", ec.message()));
  return stats;
}

}  // namespace trajpred::soak
