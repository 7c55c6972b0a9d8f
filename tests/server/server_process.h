// Test support: the trajpred-server under test as a child process (ChildServer) on free loopback
// ports, with gRPC channels to it and its failure to start failing the test.
#ifndef TRAJPRED_TESTS_SERVER_SERVER_PROCESS_H_
#define TRAJPRED_TESTS_SERVER_SERVER_PROCESS_H_

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "grpcpp/grpcpp.h"
#include "tests/harness/child_server.h"
#include "tests/server/test_models.h"
#include "trajpred/v1/trajpred.grpc.pb.h"

namespace trajpred::testing {

class ServerProcess {
 public:
  // Starts the server with --address/--metrics_address on free loopback ports, then `args`, and
  // waits (≤ 20 s) until it serves. Fails the test otherwise. max_fds > 0: the server runs with
  // that file descriptor limit, soft and hard.
  explicit ServerProcess(const std::vector<std::string>& args, int max_fds = 0);
  ~ServerProcess();  // SIGKILL if still running
  ServerProcess(const ServerProcess&) = delete;
  ServerProcess& operator=(const ServerProcess&) = delete;

  int port() const { return child_ ? child_->port() : 0; }
  int metrics_port() const { return child_ ? child_->metrics_port() : 0; }
  std::string target() const { return "127.0.0.1:" + std::to_string(port()); }
  std::shared_ptr<grpc::Channel> Channel() const;
  std::unique_ptr<trajpred::v1::TrajectoryPredictor::Stub> Stub() const;

  void Signal(int sig) const;
  // Waits ≤ timeout_s for the exit; returns the exit code, or -1 on timeout / killed by signal.
  int Wait(double timeout_s);
  // What the server logged so far ("" when it did not start: the failure has the log's end).
  std::string Log() const;

 private:
  std::string dir_;
  std::unique_ptr<ChildServer> child_;  // null when it did not start
};

// One HTTP GET on 127.0.0.1:port; the body, or "" on failure.
std::string HttpGet(int port, const std::string& path);

// Runs `command_line` through the shell with stderr folded into stdout; returns that output and
// puts the exit code (-1 if it did not exit normally) in *code.
std::string RunCommand(const std::string& command_line, int* code);

}  // namespace trajpred::testing

#endif  // TRAJPRED_TESTS_SERVER_SERVER_PROCESS_H_
