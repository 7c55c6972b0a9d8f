// floor_server ADDRESS: the floor under trajpred-server's Predict latency. A bare callback-API
// gRPC server of trajpred.v1.TrajectoryPredictor whose Predict parses the PredictRequest, as
// trajpred-server does, and answers a fixed trajectory at once: no model, no queue, no checks.
// What a Predict costs here is the gRPC round trip alone. ADDRESS is HOST:PORT or unix:PATH;
// every other method is UNIMPLEMENTED. Runs until killed.
#include <grpcpp/grpcpp.h>

#include <cstdio>
#include <memory>
#include <string>

#include "absl/synchronization/mutex.h"
#include "trajpred/v1/trajpred.grpc.pb.h"

namespace {

namespace v1 = trajpred::v1;

class FloorService final : public v1::TrajectoryPredictor::CallbackService {
 public:
  FloorService() {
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
    response->CopyFrom(fixed_);
    grpc::ServerUnaryReactor* reactor = ctx->DefaultReactor();
    reactor->Finish(grpc::Status::OK);
    return reactor;
  }

 private:
  v1::PredictResponse fixed_;
};

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: floor_server ADDRESS (HOST:PORT or unix:PATH)\n");
    return 2;
  }
  // As trajpred-server does: Debian's Abseil records every Mutex lock (gRPC's too) in a global
  // graph for deadlock detection unless told not to.
  absl::SetMutexDeadlockDetectionMode(absl::OnDeadlockCycle::kIgnore);
  FloorService service;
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
