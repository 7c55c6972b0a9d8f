// ChildServer and RunToExit against the real trajpred-server: the ports it wrote, a drain to exit
// 0, each way a start fails named as such, the file descriptor limit it was given, and a run to
// the exit bounded by its timeout.
#include "tests/harness/child_server.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace trajpred::testing {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

// True when something accepts TCP connections on 127.0.0.1:port.
bool Listens(int port) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  const bool connected = connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0;
  close(fd);
  return connected;
}

class ChildServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string pattern = (std::filesystem::temp_directory_path() / "child_server_XXXXXX").string();
    ASSERT_NE(mkdtemp(pattern.data()), nullptr);
    dir_ = pattern;
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  // The server on free loopback ports, serving a model file that is absent (it starts anyway:
  // liveness does not need weights), then `args`.
  ChildServer::Options ServerOptions(const std::vector<std::string>& args) const {
    ChildServer::Options o;
    o.binary = TRAJPRED_SERVER_BINARY;
    o.args = {"--address=127.0.0.1:0", "--metrics_address=127.0.0.1:0",
              "--model=m=" + dir_ + "/absent.safetensors"};
    o.args.insert(o.args.end(), args.begin(), args.end());
    o.dir = dir_;
    return o;
  }

  std::string dir_;
};

TEST_F(ChildServerTest, ServesOnThePortsItWroteAndDrainsToExitZero) {
  absl::StatusOr<std::unique_ptr<ChildServer>> server = ChildServer::Start(ServerOptions({}));
  ASSERT_TRUE(server.ok()) << server.status();
  ChildServer& child = **server;
  EXPECT_GT(child.pid(), 0);
  EXPECT_TRUE(Listens(child.port())) << child.port();
  EXPECT_TRUE(Listens(child.metrics_port())) << child.metrics_port();
  EXPECT_EQ(child.log_path(), dir_ + "/server.log");
  EXPECT_THAT(child.Log(), HasSubstr("serving"));
  EXPECT_TRUE(absl::IsDeadlineExceeded(child.Wait(absl::ZeroDuration()).status()));
  absl::StatusOr<int> code = child.Stop(absl::Seconds(30));
  ASSERT_TRUE(code.ok()) << code.status() << "\n" << child.Log();
  EXPECT_EQ(*code, 0);
  EXPECT_THAT(child.Log(), HasSubstr("drained"));
  EXPECT_EQ(child.Wait(absl::ZeroDuration()).status().code(),
            absl::StatusCode::kFailedPrecondition);
}

TEST_F(ChildServerTest, AnExitAtStartIsNamedWithItsCodeAndTheReasonFromItsLog) {
  absl::StatusOr<std::unique_ptr<ChildServer>> server =
      ChildServer::Start(ServerOptions({"--max_batch=0"}));
  ASSERT_EQ(server.status().code(), absl::StatusCode::kFailedPrecondition) << server.status();
  EXPECT_THAT(server.status().message(), HasSubstr("exited at start (code 2)"));
  EXPECT_THAT(server.status().message(), HasSubstr("its log (" + dir_ + "/server.log) ends:\n"));
  EXPECT_THAT(server.status().message(),
              HasSubstr("--max_batch must be between 1 and 65536, got 0"));
}

TEST_F(ChildServerTest, ABinaryThatCannotRunIsNamed) {
  ChildServer::Options o = ServerOptions({});
  o.binary = dir_ + "/no-such-server";
  absl::StatusOr<std::unique_ptr<ChildServer>> server = ChildServer::Start(o);
  EXPECT_EQ(server.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(server.status().message(), HasSubstr("cannot run the server " + o.binary));
}

TEST_F(ChildServerTest, AKilledServerIsInternalNamingTheSignal) {
  absl::StatusOr<std::unique_ptr<ChildServer>> server = ChildServer::Start(ServerOptions({}));
  ASSERT_TRUE(server.ok()) << server.status();
  (*server)->Signal(SIGKILL);
  absl::StatusOr<int> code = (*server)->Wait(absl::Seconds(30));
  EXPECT_EQ(code.status().code(), absl::StatusCode::kInternal);
  EXPECT_THAT(code.status().message(), HasSubstr("killed by signal 9"));
}

TEST_F(ChildServerTest, MaxFdsIsTheServersDescriptorLimit) {
  ChildServer::Options o = ServerOptions({});
  o.max_fds = 64;
  absl::StatusOr<std::unique_ptr<ChildServer>> server = ChildServer::Start(o);
  ASSERT_TRUE(server.ok()) << server.status();
  std::ifstream limits("/proc/" + std::to_string((*server)->pid()) + "/limits");
  std::string line;
  while (std::getline(limits, line) && !line.starts_with("Max open files")) {
  }
  EXPECT_THAT(line, ::testing::MatchesRegex("Max open files +64 +64 +files *"));
}

TEST(RunToExitTest, GivesTheExitCodeAndBothOutputs) {
  absl::StatusOr<ProcessExit> version =
      RunToExit(TRAJPRED_SERVER_BINARY, {"--version"}, absl::Seconds(20));
  ASSERT_TRUE(version.ok()) << version.status();
  EXPECT_EQ(version->code, 0);
  EXPECT_THAT(version->output, StartsWith("trajpred-server "));

  absl::StatusOr<ProcessExit> refused =
      RunToExit(TRAJPRED_SERVER_BINARY, {"--max_batch=0"}, absl::Seconds(20));
  ASSERT_TRUE(refused.ok()) << refused.status();
  EXPECT_EQ(refused->code, 2);
  EXPECT_THAT(refused->output, HasSubstr("--max_batch must be between 1 and 65536, got 0"));
}

TEST(RunToExitTest, AServerThatRunsOnIsKilledAtTheTimeout) {
  absl::StatusOr<ProcessExit> run =
      RunToExit(TRAJPRED_SERVER_BINARY,
                {"--address=127.0.0.1:0", "--metrics_address=", "--model=m=/absent.safetensors"},
                absl::Seconds(1));
  EXPECT_TRUE(absl::IsDeadlineExceeded(run.status())) << run.status();
  EXPECT_THAT(run.status().message(), HasSubstr("still ran after 1s"));
}

TEST(RunToExitTest, ABinaryThatCannotRunIsNamed) {
  absl::StatusOr<ProcessExit> run = RunToExit("/no-such-server", {}, absl::Seconds(1));
  EXPECT_EQ(run.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(run.status().message(), HasSubstr("cannot run the server /no-such-server"));
}

}  // namespace
}  // namespace trajpred::testing
