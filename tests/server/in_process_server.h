// The fixture of the tests that run the Server in-process: a cnn_lstm weights file served as
// "cnn" from a fresh directory (dir_), options that serve it on free loopback ports with two
// workers and no reload polling, and gRPC channels of their own to it.
#ifndef TRAJPRED_TESTS_SERVER_IN_PROCESS_SERVER_H_
#define TRAJPRED_TESTS_SERVER_IN_PROCESS_SERVER_H_

#include <chrono>
#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "absl/time/time.h"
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

// Unary calls in flight at once through gRPC's callback API, each with its own context, answer
// and final status, so that a test can hold many open and then wait for all of them.
template <typename Response>
class AsyncCalls {
 public:
  struct Call {
    grpc::ClientContext ctx;
    Response response;
    grpc::Status status;
  };
  using Done = std::function<void(grpc::Status)>;

  // Starts `count` calls, each with `deadline`: `start(i, call, done)` issues call i on `call`'s
  // context and answer and hands gRPC `done` as the callback.
  void Start(int count, absl::Duration deadline,
             const std::function<void(int, Call*, Done)>& start) {
    for (int i = 0; i < count; ++i) {
      calls_.push_back(std::make_unique<Call>());
      Call* call = calls_.back().get();
      call->ctx.set_deadline(std::chrono::system_clock::now() + absl::ToChronoSeconds(deadline));
      start(i, call, [this, call](grpc::Status status) {
        std::lock_guard<std::mutex> lock(mu_);
        call->status = std::move(status);
        ++done_;
        cv_.notify_all();
      });
    }
  }
  // Whether every started call finished within `timeout`.
  bool AwaitAll(absl::Duration timeout) {
    std::unique_lock<std::mutex> lock(mu_);
    return cv_.wait_for(lock, absl::ToChronoSeconds(timeout),
                        [&] { return done_ == static_cast<int>(calls_.size()); });
  }
  // Read only after AwaitAll returned true.
  const std::vector<std::unique_ptr<Call>>& calls() const { return calls_; }

 private:
  std::vector<std::unique_ptr<Call>> calls_;
  std::mutex mu_;
  std::condition_variable cv_;
  int done_ = 0;
};

}  // namespace trajpred::testing

#endif  // TRAJPRED_TESTS_SERVER_IN_PROCESS_SERVER_H_
