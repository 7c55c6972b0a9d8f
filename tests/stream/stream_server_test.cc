#include "tests/stream/stream_server_test.h"

#include <chrono>
#include <cstdint>
#include <filesystem>

#include "tests/server/test_models.h"

namespace trajpred::testing {

void StreamServerTest::StartServer(const std::vector<std::string>& extra) {
  dir_ = MakeTempDir("stream");
  model_path_ = dir_ + "/cnn.safetensors";
  WriteFile(model_path_, ModelBytes(Architecture::kCnnLstm, 7));
  std::vector<std::string> args = {"--model", "cnn_lstm=" + model_path_, "--workers", "2"};
  args.insert(args.end(), extra.begin(), extra.end());
  server_ = std::make_unique<ServerProcess>(args);
  stub_ = trajpred::v1::SceneStream::NewStub(server_->Channel());
}

void StreamServerTest::TearDown() {
  server_.reset();
  if (!dir_.empty()) std::filesystem::remove_all(dir_);
}

std::unique_ptr<Stream> StreamServerTest::Open(grpc::ClientContext* ctx, double timeout_s) {
  ctx->set_deadline(std::chrono::system_clock::now() +
                    std::chrono::milliseconds(static_cast<int64_t>(timeout_s * 1000)));
  return stub_->StreamScene(ctx);
}

bool StreamServerTest::Send(Stream& stream, const trajpred::v1::SceneFrame& frame) {
  trajpred::v1::StreamRequest request;
  *request.mutable_frame() = frame;
  return stream.Write(request);
}

}  // namespace trajpred::testing
