// The gRPC service trajpred.v1.TrajectoryPredictor (raw callback API, server/unary_call.h):
// parses and validates each request on the network thread, hands the forward pass to the
// InferenceQueue and answers from the worker that ran it, so network threads never wait for
// inference. Calls beyond max_concurrent_calls in flight, calls on a connection whose client is
// not reading its answers, and calls arriving while draining are refused at once; Drain()
// answers the calls still running UNAVAILABLE.
#ifndef TRAJPRED_SERVER_PREDICTION_SERVICE_H_
#define TRAJPRED_SERVER_PREDICTION_SERVICE_H_

#include <cstdint>
#include <memory>
#include <string>

#include "absl/time/time.h"
#include "grpcpp/grpcpp.h"
#include "server/inference_queue.h"
#include "server/metrics.h"
#include "server/model_registry.h"
#include "server/token_check.h"
#include "server/unary_call.h"
#include "trajpred/v1/trajpred.grpc.pb.h"

namespace trajpred::server {

namespace internal {
using Tp = trajpred::v1::TrajectoryPredictor;
using RawTrajectoryPredictor =
    Tp::WithRawCallbackMethod_Predict<Tp::WithRawCallbackMethod_BatchPredict<
        Tp::WithRawCallbackMethod_GetModelInfo<Tp::WithRawCallbackMethod_ListModels<Tp::Service>>>>;
}  // namespace internal

class PredictionService final : public internal::RawTrajectoryPredictor {
 public:
  struct Options {
    int max_batch_scenes = 4096;  // BatchPredict larger than this is INVALID_ARGUMENT
    int min_chunk_scenes = 16;    // a BatchPredict is split into at most one chunk per worker
    // Calls in flight (received, not yet answered) beyond which a call gets RESOURCE_EXHAUSTED
    // naming the bound.
    int max_concurrent_calls = 4096;
    // Answers not yet sent on one connection, and how long one may wait (UnaryCallSet).
    UnaryCallSet::Options delivery;
    const TokenCheck* token = nullptr;  // non-null: every call needs one of its tokens
  };

  PredictionService(ModelRegistry* registry, InferenceQueue* queue, Metrics* metrics,
                    Options options);

  grpc::ServerUnaryReactor* Predict(grpc::CallbackServerContext* ctx,
                                    const grpc::ByteBuffer* request,
                                    grpc::ByteBuffer* response) override;
  grpc::ServerUnaryReactor* BatchPredict(grpc::CallbackServerContext* ctx,
                                         const grpc::ByteBuffer* request,
                                         grpc::ByteBuffer* response) override;
  grpc::ServerUnaryReactor* GetModelInfo(grpc::CallbackServerContext* ctx,
                                         const grpc::ByteBuffer* request,
                                         grpc::ByteBuffer* response) override;
  grpc::ServerUnaryReactor* ListModels(grpc::CallbackServerContext* ctx,
                                       const grpc::ByteBuffer* request,
                                       grpc::ByteBuffer* response) override;

  // Calls whose handler ran, and those answered: equal once drained.
  int64_t calls_started() const { return calls_.started(); }
  int64_t calls_finished() const { return calls_.finished(); }

  // The drain: calls arriving from now on are answered UNAVAILABLE at once; the calls running
  // get until `deadline` to finish, and the rest are then answered UNAVAILABLE (the status
  // clients retry on another replica). Returns how many that were.
  int Drain(absl::Time deadline);

 private:
  // OK when the call may proceed: not draining, its connection reading its answers, under the
  // in-flight bound, authorized.
  grpc::Status Admit(const UnaryCall& call, const grpc::CallbackServerContext& ctx);
  // Claims and finishes `call`; false when someone else had claimed it.
  static bool Finish(UnaryCall& call, const grpc::Status& status,
                     const google::protobuf::MessageLite* response = nullptr);

  ModelRegistry* const registry_;
  InferenceQueue* const queue_;
  Metrics* const metrics_;
  const Options options_;
  UnaryCallSet calls_;
};

// The wire form of a registry entry.
void FillModelInfo(const ModelStatus& status, trajpred::v1::ModelInfo* info);

// The status of a call caught by the drain.
grpc::Status ShuttingDownStatus();

}  // namespace trajpred::server

#endif  // TRAJPRED_SERVER_PREDICTION_SERVICE_H_
