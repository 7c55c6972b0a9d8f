// floor_server ADDRESS [BUSY_US]: the floor under trajpred-server's Predict latency. A bare
// callback-API gRPC server of trajpred.v1.TrajectoryPredictor whose Predict parses the
// PredictRequest, as trajpred-server does, and answers a fixed trajectory at once: no model, no
// queue, no checks. What a Predict costs here is the gRPC round trip alone. With BUSY_US, each
// Predict first keeps its thread busy that many microseconds (a clock loop, no memory traffic):
// the round trip of a server whose only work is a model of that duration. ADDRESS is HOST:PORT
// or unix:PATH; every other method is UNIMPLEMENTED. Runs until killed.
#include <grpcpp/grpcpp.h>

#include <chrono>
#include <cstdio>
#include <memory>
#include <string>

#include "absl/strings/numbers.h"
#include "absl/synchronization/mutex.h"
#include "trajpred/v1/trajpred.grpc.pb.h"

namespace {

namespace v1 = trajpred::v1;

class FloorService final : public v1::TrajectoryPredictor::CallbackService {
 public:
  explicit FloorService(std::chrono::microseconds busy) : busy_(busy) {
    for (int t = 0; t < 10; ++t) {
      v1::Point* p = fixed_.mutable_trajectory()->add_points();
      p->set_x(3.7);
      p->set_y(12.5 * (t + 1));
    }
    fixed_.mutable_model()->set_name("floor");
  }

  grpc::ServerUnaryReactor* Predict(grpc::CallbackServerContext* ctx,
                                    const v1::PredictRequest* /*parsed by gRPC already*/,
                                    v1::PredictResponse* response) override {
    const auto start = std::chrono::steady_clock::now();
    while (std::chrono::steady_clock::now() - start < busy_) {
    }
    response->CopyFrom(fixed_);
    grpc::ServerUnaryReactor* reactor = ctx->DefaultReactor();
    reactor->Finish(grpc::Status::OK);
    return reactor;
  }

 private:
  const std::chrono::microseconds busy_;
  v1::PredictResponse fixed_;
};

}  // namespace

int main(int argc, char** argv) {
  int busy_us = 0;
  if ((argc != 2 && argc != 3) ||
      (argc == 3 && (!absl::SimpleAtoi(argv[2], &busy_us) || busy_us < 0))) {
    std::fprintf(stderr,
                 "usage: floor_server ADDRESS [BUSY_US] (ADDRESS: HOST:PORT or unix:PATH; "
                 "BUSY_US: microseconds of busy work per Predict, an integer >= 0)\n");
    return 2;
  }
  // As trajpred-server does: Debian's Abseil records every Mutex lock (gRPC's too) in a global
  // graph for deadlock detection unless told not to.
  absl::SetMutexDeadlockDetectionMode(absl::OnDeadlockCycle::kIgnore);
  FloorService service{std::chrono::microseconds(busy_us)};
  grpc::ServerBuilder builder;
  int port = 0;
  builder.AddListeningPort(argv[1], grpc::InsecureServerCredentials(), &port);
  builder.RegisterService(&service);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (server == nullptr || port == 0) {
    std::fprintf(stderr, "floor_server: cannot listen on %s\n", argv[1]);
    return 1;
  }
  std::printf("floor_server listening on %s (port %d)\n", argv[1], port);
  std::fflush(stdout);
  server->Wait();
  return 0;
}
