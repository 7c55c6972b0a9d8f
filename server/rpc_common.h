// What every trajpred gRPC service does the same way: naming the model behind an answer and
// checking the bearer token.
#ifndef TRAJPRED_SERVER_RPC_COMMON_H_
#define TRAJPRED_SERVER_RPC_COMMON_H_

#include "absl/strings/string_view.h"
#include "grpcpp/grpcpp.h"
#include "server/model_registry.h"
#include "trajpred/v1/trajpred.pb.h"

namespace trajpred::server {

// The model's name, weights version and architecture, as every response carries them.
void FillModelRef(const ServedModel& model, trajpred::v1::ModelRef* ref);

// OK when `bearer_token` is empty (no token configured) or the call's metadata carries
// "authorization: Bearer <bearer_token>", compared in constant time so that the token cannot be
// guessed byte by byte from timings; UNAUTHENTICATED saying what is missing otherwise.
grpc::Status CheckBearerToken(const grpc::CallbackServerContext& ctx,
                              absl::string_view bearer_token);

}  // namespace trajpred::server

#endif  // TRAJPRED_SERVER_RPC_COMMON_H_
