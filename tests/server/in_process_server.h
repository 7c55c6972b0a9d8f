// The fixture of the tests that run the Server in-process: a cnn_lstm weights file served as
// "cnn" from a fresh directory (dir_), options that serve it on free loopback ports with two
// workers and no reload polling, and gRPC channels of their own to it.
#ifndef TRAJPRED_TESTS_SERVER_IN_PROCESS_SERVER_H_
#define TRAJPRED_TESTS_SERVER_IN_PROCESS_SERVER_H_

#include <memory>
#include <string>

#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "server/server.h"
#include "trajpred/v1/trajpred.grpc.pb.h"

namespace trajpred::testing {

class InProcessServerTest : public ::testing::Test {
 protected:
  void SetUp() override;
  void TearDown() override;

  server::Server::Options Options() const;
  // The started server; nullptr, with the test failed, when it did not start.
  static std::unique_ptr<server::Server> Start(server::Server::Options options);
  // A channel with a connection of its own, so that tests do not share one by accident.
  static std::shared_ptr<grpc::Channel> Channel(int port);
  static std::unique_ptr<trajpred::v1::TrajectoryPredictor::Stub> Stub(
      const server::Server& server);

  std::string dir_;
};

}  // namespace trajpred::testing

#endif  // TRAJPRED_TESTS_SERVER_IN_PROCESS_SERVER_H_
