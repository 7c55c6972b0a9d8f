// The gRPC service trajpred.v1.TrajectoryPredictor (callback API): validates and converts each
// request on the network thread, hands the forward pass to the InferenceQueue and answers from
// the worker that ran it, so network threads never wait for inference.
#ifndef TRAJPRED_SERVER_PREDICTION_SERVICE_H_
#define TRAJPRED_SERVER_PREDICTION_SERVICE_H_

#include <atomic>
#include <cstdint>
#include <string>

#include "grpcpp/grpcpp.h"
#include "server/arena_allocator.h"
#include "server/inference_queue.h"
#include "server/metrics.h"
#include "server/model_registry.h"
#include "trajpred/v1/trajpred.grpc.pb.h"

namespace trajpred::server {

class PredictionService final : public trajpred::v1::TrajectoryPredictor::CallbackService {
 public:
  struct Options {
    int max_batch_scenes = 4096;  // BatchPredict larger than this is INVALID_ARGUMENT
    int min_chunk_scenes = 16;    // a BatchPredict is split into at most one chunk per worker
    std::string bearer_token;     // non-empty: every call needs "authorization: Bearer <token>"
  };

  PredictionService(ModelRegistry* registry, InferenceQueue* queue, Metrics* metrics,
                    Options options);

  grpc::ServerUnaryReactor* Predict(grpc::CallbackServerContext* ctx,
                                    const trajpred::v1::PredictRequest* request,
                                    trajpred::v1::PredictResponse* response) override;
  grpc::ServerUnaryReactor* BatchPredict(grpc::CallbackServerContext* ctx,
                                         const trajpred::v1::BatchPredictRequest* request,
                                         trajpred::v1::BatchPredictResponse* response) override;
  grpc::ServerUnaryReactor* GetModelInfo(grpc::CallbackServerContext* ctx,
                                         const trajpred::v1::GetModelInfoRequest* request,
                                         trajpred::v1::GetModelInfoResponse* response) override;
  grpc::ServerUnaryReactor* ListModels(grpc::CallbackServerContext* ctx,
                                       const trajpred::v1::ListModelsRequest* request,
                                       trajpred::v1::ListModelsResponse* response) override;

  // Calls whose handler ran, and those answered: equal once drained.
  int64_t calls_started() const { return started_.load(); }
  int64_t calls_finished() const { return finished_.load(); }

 private:
  // Empty status when the call may proceed.
  grpc::Status Authorize(const grpc::CallbackServerContext& ctx) const;
  void Finish(grpc::ServerUnaryReactor* reactor, Method method, absl::Time start,
              const grpc::Status& status);

  ModelRegistry* const registry_;
  InferenceQueue* const queue_;
  Metrics* const metrics_;
  const Options options_;
  ArenaAllocator<trajpred::v1::PredictRequest, trajpred::v1::PredictResponse> predict_arena_;
  ArenaAllocator<trajpred::v1::BatchPredictRequest, trajpred::v1::BatchPredictResponse>
      batch_arena_;
  std::atomic<int64_t> started_{0};
  std::atomic<int64_t> finished_{0};
};

// The wire form of a registry entry.
void FillModelInfo(const ModelStatus& status, trajpred::v1::ModelInfo* info);

}  // namespace trajpred::server

#endif  // TRAJPRED_SERVER_PREDICTION_SERVICE_H_
