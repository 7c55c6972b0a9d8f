// Test support: weights files made with InitParams, and the real trajpred-server binary run as a
// child process on a free loopback port, stopped by signal.
#ifndef TRAJPRED_TESTS_SERVER_SERVER_PROCESS_H_
#define TRAJPRED_TESTS_SERVER_SERVER_PROCESS_H_

#include <sys/types.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "grpcpp/grpcpp.h"
#include "tests/server/test_models.h"
#include "trajpred/v1/trajpred.grpc.pb.h"

namespace trajpred::testing {

class ServerProcess {
 public:
  // Starts the server with `args` plus --address/--metrics_address on free loopback ports and
  // waits (≤ 20 s) until it serves. Fails the test otherwise. max_fds > 0: the server runs with
  // that file descriptor limit, soft and hard.
  explicit ServerProcess(const std::vector<std::string>& args, int max_fds = 0);
  ~ServerProcess();  // SIGKILL if still running

  int port() const { return port_; }
  int metrics_port() const { return metrics_port_; }
  std::string target() const { return "127.0.0.1:" + std::to_string(port_); }
  std::shared_ptr<grpc::Channel> Channel() const;
  std::unique_ptr<trajpred::v1::TrajectoryPredictor::Stub> Stub() const;

  void Signal(int sig) const;
  // Waits ≤ timeout_s for the exit; returns the exit code, or -1 on timeout / killed by signal.
  int Wait(double timeout_s);
  // What the server logged so far.
  std::string Log() const;

 private:
  // gtest assertions need a void function
  void Start(const std::vector<std::string>& args, int max_fds);

  pid_t pid_ = -1;
  int port_ = 0;
  int metrics_port_ = 0;
  std::string dir_;
};

// One HTTP GET on 127.0.0.1:port; the body, or "" on failure.
std::string HttpGet(int port, const std::string& path);

// Runs `command_line` through the shell with stderr folded into stdout; returns that output and
// puts the exit code (-1 if it did not exit normally) in *code.
std::string RunCommand(const std::string& command_line, int* code);

}  // namespace trajpred::testing

#endif  // TRAJPRED_TESTS_SERVER_SERVER_PROCESS_H_
