// The fixture of the SceneStream tests against the real trajpred-server: a cnn_lstm model
// (InitParams, seed 7) served as "cnn_lstm" by two inference workers, and the stream calls the
// tests make.
#ifndef TRAJPRED_TESTS_STREAM_STREAM_SERVER_TEST_H_
#define TRAJPRED_TESTS_STREAM_STREAM_SERVER_TEST_H_

#include <memory>
#include <string>
#include <vector>

#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "tests/server/server_process.h"
#include "trajpred/v1/stream.grpc.pb.h"

namespace trajpred::testing {

// A SceneStream call, client side.
using Stream = grpc::ClientReaderWriter<trajpred::v1::StreamRequest, trajpred::v1::FrameResult>;

class StreamServerTest : public ::testing::Test {
 protected:
  // Writes the model to a fresh directory and starts the server with `--model cnn_lstm=PATH
  // --workers 2` and `extra`.
  void StartServer(const std::vector<std::string>& extra = {});
  void TearDown() override;

  // A stream whose call ends after `timeout_s`.
  std::unique_ptr<Stream> Open(grpc::ClientContext* ctx, double timeout_s = 60);
  // Writes `frame` as a StreamRequest; false once the stream is broken.
  static bool Send(Stream& stream, const trajpred::v1::SceneFrame& frame);

  std::string dir_;
  std::string model_path_;  // the served weights; a test may replace them
  std::unique_ptr<ServerProcess> server_;
  std::unique_ptr<trajpred::v1::SceneStream::Stub> stub_;
};

}  // namespace trajpred::testing

#endif  // TRAJPRED_TESTS_STREAM_STREAM_SERVER_TEST_H_
