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
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/synchronization/mutex.h"
#include "trajpred/v1/trajpred.grpc.pb.h"
#include "util/flags.h"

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
  constexpr char kProgram[] = "floor_server";
  const std::vector<std::string> args = trajpred::ParseFlagsOrExit(
      argc, argv, kProgram,
      "usage: floor_server ADDRESS [BUSY_US]\nA bare gRPC server answering every Predict with a "
      "fixed trajectory: the floor under\ntrajpred-server's latency (docs/BENCHMARKS.md). "
      "ADDRESS: HOST:PORT or unix:PATH;\nBUSY_US: microseconds of busy work per Predict, an "
      "integer >= 0.");
  int busy_us = 0;
  if (args.size() != 1 && args.size() != 2) {
    return trajpred::UsageError(kProgram, "takes ADDRESS [BUSY_US] (floor_server --help)");
  }
  if (args.size() == 2 && (!absl::SimpleAtoi(args[1], &busy_us) || busy_us < 0)) {
    return trajpred::UsageError(kProgram, "BUSY_US must be an integer >= 0, got '" + args[1] + "'");
  }
  const std::string& address = args[0];
  // As trajpred-server does: Debian's Abseil records every Mutex lock (gRPC's too) in a global
  // graph for deadlock detection unless told not to.
  absl::SetMutexDeadlockDetectionMode(absl::OnDeadlockCycle::kIgnore);
  FloorService service{std::chrono::microseconds(busy_us)};
  grpc::ServerBuilder builder;
  int port = 0;
  builder.AddListeningPort(address, grpc::InsecureServerCredentials(), &port);
  builder.RegisterService(&service);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (server == nullptr || port == 0) {
    std::fprintf(stderr, "floor_server: cannot listen on %s\n", address.c_str());
    return 1;
  }
  std::printf("floor_server listening on %s (port %d)\n", address.c_str(), port);
  std::fflush(stdout);
  server->Wait();
  return 0;
}
