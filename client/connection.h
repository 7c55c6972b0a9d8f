// How the clients reach a server. The connection flags are defined here once: --target, --tls,
// --tls_ca, --tls_cert, --tls_key (mTLS), --tls_server_name, --token_file (a bearer token read
// from a file, so that it does not show in `ps`) and --timeout (the per-call deadline).
#ifndef TRAJPRED_CLIENT_CONNECTION_H_
#define TRAJPRED_CLIENT_CONNECTION_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "grpcpp/grpcpp.h"

namespace trajpred::client {

// The names of the connection flags, in --help order, for every command that connects.
std::vector<std::string> ConnectionFlagNames();

class Connection {
 public:
  // From the connection flags. Every error names its flag and is the command line's fault
  // (--timeout not a positive finite duration, --tls_cert without --tls_key, a file that cannot
  // be read), so callers report it as a usage error.
  static absl::StatusOr<Connection> FromFlags();

  // A new channel (each one its own HTTP/2 connection).
  std::shared_ptr<grpc::Channel> NewChannel() const;
  // Sets the deadline (now + --timeout) and the token.
  void Prepare(grpc::ClientContext* ctx) const;
  const std::string& target() const { return target_; }

 private:
  std::string target_;
  std::shared_ptr<grpc::ChannelCredentials> credentials_;
  std::string server_name_;
  std::string token_;
  absl::Duration timeout_;
};

// The name gRPC gives a status code ("NOT_FOUND"); "" for a number outside the code range.
std::string StatusCodeName(int code);

// "CODE: message" for a failed call.
std::string Describe(const grpc::Status& status);

}  // namespace trajpred::client

#endif  // TRAJPRED_CLIENT_CONNECTION_H_
