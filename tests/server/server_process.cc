#include "tests/server/server_process.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "gtest/gtest.h"

namespace trajpred::testing {

ServerProcess::ServerProcess(const std::vector<std::string>& args, int max_fds)
    : dir_(MakeTempDir("server")) {
  ChildServer::Options options;
  options.binary = TRAJPRED_SERVER_BINARY;
  options.args = {"--address", "127.0.0.1:0", "--metrics_address", "127.0.0.1:0"};
  options.args.insert(options.args.end(), args.begin(), args.end());
  options.dir = dir_;
  options.max_fds = max_fds;
  absl::StatusOr<std::unique_ptr<ChildServer>> child = ChildServer::Start(std::move(options));
  if (child.ok()) {
    child_ = *std::move(child);
  } else {
    ADD_FAILURE() << child.status();
  }
}

ServerProcess::~ServerProcess() {
  child_.reset();
  std::filesystem::remove_all(dir_);
}

std::shared_ptr<grpc::Channel> ServerProcess::Channel() const {
  grpc::ChannelArguments channel_args;
  // A fresh connection per channel, so tests do not share one HTTP/2 connection by accident.
  channel_args.SetInt("grpc.use_local_subchannel_pool", 1);
  return grpc::CreateCustomChannel(target(), grpc::InsecureChannelCredentials(), channel_args);
}

std::unique_ptr<trajpred::v1::TrajectoryPredictor::Stub> ServerProcess::Stub() const {
  return trajpred::v1::TrajectoryPredictor::NewStub(Channel());
}

void ServerProcess::Signal(int sig) const {
  if (child_) child_->Signal(sig);
}

int ServerProcess::Wait(double timeout_s) {
  if (!child_) return -1;
  absl::StatusOr<int> code = child_->Wait(absl::Milliseconds(timeout_s * 1000));
  return code.ok() ? *code : -1;
}

std::string ServerProcess::Log() const { return child_ ? child_->Log() : ""; }

std::string HttpGet(int port, const std::string& path) {
  int fd = socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return "";
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  timeval tv{5, 0};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  if (connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    close(fd);
    return "";
  }
  const std::string request =
      "GET " + path + " HTTP/1.0\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n";
  if (write(fd, request.data(), request.size()) != static_cast<ssize_t>(request.size())) {
    close(fd);
    return "";
  }
  std::string response;
  char buf[4096];
  for (ssize_t n; (n = read(fd, buf, sizeof buf)) > 0;) response.append(buf, n);
  close(fd);
  const size_t body = response.find("\r\n\r\n");
  return body == std::string::npos ? "" : response.substr(body + 4);
}

std::string RunCommand(const std::string& command_line, int* code) {
  FILE* pipe = popen((command_line + " 2>&1").c_str(), "r");
  std::string out;
  char buf[4096];
  for (size_t n; (n = fread(buf, 1, sizeof buf, pipe)) > 0;) out.append(buf, n);
  const int status = pclose(pipe);
  *code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return out;
}

}  // namespace trajpred::testing
