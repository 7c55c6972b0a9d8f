#include "tests/server/batch_load.h"

#include <chrono>
#include <random>

#include "client/generated_scenes.h"

namespace trajpred::testing {

namespace v1 = trajpred::v1;

BatchLoad::BatchLoad(StubFactory new_stub, int callers) {
  for (int c = 0; c < callers; ++c) {
    callers_.emplace_back([this, c, new_stub] {
      auto stub = new_stub();
      std::mt19937_64 rng(100 + c);
      v1::BatchPredictRequest request;
      for (int i = 0; i < 64; ++i) *request.add_scenes() = client::GenerateScene(rng);
      while (!stop_.load()) {
        v1::BatchPredictResponse response;
        grpc::ClientContext ctx;
        ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(20));
        grpc::Status status = stub->BatchPredict(&ctx, request, &response);
        if (status.ok() && response.results_size() == 64) {
          ok_++;
        } else if (status.error_code() == grpc::StatusCode::UNAVAILABLE &&
                   status.error_message().find("shutting down") != std::string::npos) {
          drained_++;
          std::this_thread::sleep_for(std::chrono::milliseconds(5));
        } else if (status.error_code() == grpc::StatusCode::UNAVAILABLE ||
                   status.error_code() == grpc::StatusCode::CANCELLED) {
          not_accepted_++;
          std::this_thread::sleep_for(std::chrono::milliseconds(5));
        } else {
          if (broken_++ == 0) {
            std::lock_guard<std::mutex> lock(mu_);
            first_broken_ = std::to_string(status.error_code()) + " " + status.error_message();
          }
        }
      }
    });
  }
}

BatchLoad::~BatchLoad() { Stop(); }

void BatchLoad::WaitForOk(int calls) const {
  while (ok_.load() < calls) std::this_thread::sleep_for(std::chrono::milliseconds(5));
}

void BatchLoad::Stop() {
  stop_ = true;
  for (std::thread& t : callers_) {
    if (t.joinable()) t.join();
  }
}

std::string BatchLoad::first_broken() const {
  std::lock_guard<std::mutex> lock(mu_);
  return first_broken_;
}

}  // namespace trajpred::testing
