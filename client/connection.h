// How the clients reach a server: --target, plaintext or TLS (optionally with a client
// certificate for mTLS), an optional bearer token, and a per-call timeout.
#ifndef TRAJPRED_CLIENT_CONNECTION_H_
#define TRAJPRED_CLIENT_CONNECTION_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "grpcpp/grpcpp.h"
#include "train/args.h"

namespace trajpred::client {

// The flags every client command takes.
std::vector<FlagSpec> ConnectionFlags();

class Connection {
 public:
  static absl::StatusOr<Connection> FromArgs(const Args& args);

  // A new channel (each one its own HTTP/2 connection).
  std::shared_ptr<grpc::Channel> NewChannel() const;
  // Sets the deadline and the token.
  void Prepare(grpc::ClientContext* ctx) const;
  double timeout_s() const { return timeout_s_; }

 private:
  std::string target_;
  std::shared_ptr<grpc::ChannelCredentials> credentials_;
  std::string server_name_;
  std::string token_;
  double timeout_s_ = 10;
};

// "CODE: message" for a failed call.
std::string Describe(const grpc::Status& status);

}  // namespace trajpred::client

#endif  // TRAJPRED_CLIENT_CONNECTION_H_
