#include "tests/server/in_process_server.h"

#include <filesystem>
#include <utility>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "tests/server/test_models.h"

namespace trajpred::testing {

void InProcessServerTest::SetUp() {
  dir_ = MakeTempDir("in_process_server");
  WriteFile(dir_ + "/cnn.safetensors", ModelBytes(Architecture::kCnnLstm, 3));
}

void InProcessServerTest::TearDown() { std::filesystem::remove_all(dir_); }

server::Server::Options InProcessServerTest::Options() const {
  server::Server::Options o;
  o.models = {{"cnn", dir_ + "/cnn.safetensors"}};
  o.address = "127.0.0.1:0";
  o.metrics_address = "127.0.0.1:0";
  o.workers = 2;
  o.reload_interval = absl::ZeroDuration();
  return o;
}

std::unique_ptr<server::Server> InProcessServerTest::Start(server::Server::Options options) {
  absl::StatusOr<std::unique_ptr<server::Server>> server =
      server::Server::Start(std::move(options));
  EXPECT_TRUE(server.ok()) << server.status();
  return server.ok() ? *std::move(server) : nullptr;
}

std::shared_ptr<grpc::Channel> InProcessServerTest::Channel(int port) {
  grpc::ChannelArguments args;
  args.SetInt("grpc.use_local_subchannel_pool", 1);
  return grpc::CreateCustomChannel("127.0.0.1:" + std::to_string(port),
                                   grpc::InsecureChannelCredentials(), args);
}

std::unique_ptr<trajpred::v1::TrajectoryPredictor::Stub> InProcessServerTest::Stub(
    const server::Server& server) {
  return trajpred::v1::TrajectoryPredictor::NewStub(Channel(server.port()));
}

}  // namespace trajpred::testing
