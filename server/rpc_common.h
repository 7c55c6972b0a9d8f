// What every trajpred gRPC service does the same way: naming the model behind an answer, and
// keeping what a client sent short where a status or a log line repeats it (the bearer token is
// checked by server/token_check.h).
#ifndef TRAJPRED_SERVER_RPC_COMMON_H_
#define TRAJPRED_SERVER_RPC_COMMON_H_

#include <cstddef>
#include <string>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"
#include "grpcpp/grpcpp.h"
#include "server/model_registry.h"
#include "trajpred/v1/trajpred.pb.h"

namespace trajpred::server {

// The model's name, weights version and architecture, as every response carries them.
void FillModelRef(const ServedModel& model, trajpred::v1::ModelRef* ref);

// `text` if at most `max_bytes` long, otherwise its first `max_bytes` (cut at a UTF-8 character
// boundary) followed by "…(N bytes)": how a client-supplied string is quoted in a status or a
// log line, so that a client cannot make either as large as its message.
std::string ShortenForEcho(absl::string_view text, size_t max_bytes = 64);

// Longest status message sent. gRPC carries the message in a trailer, and a trailer over the
// client's metadata limit (8 KiB by default, after percent-encoding) reaches the client as
// RESOURCE_EXHAUSTED instead of the status the server sent.
inline constexpr size_t kMaxStatusMessageBytes = 1024;

// `s` as a gRPC status whose message quotes `client_text` (when given) through ShortenForEcho and
// is at most kMaxStatusMessageBytes long.
grpc::Status ToGrpcStatus(const absl::Status& s, absl::string_view client_text = {});

}  // namespace trajpred::server

#endif  // TRAJPRED_SERVER_RPC_COMMON_H_
