// How the clients reach a server or a set of replicas. The connection flags are defined here
// once: --target (HOST:PORT or any gRPC target URI), --lb_policy, --tls, --tls_ca, --tls_cert,
// --tls_key (mTLS), --tls_server_name, --token_file (a bearer token read from a file, so that it
// does not show in `ps`) and --timeout (the per-call deadline).
//
// `replay` also takes a list of replicas as HOST:PORT,HOST:PORT,… (ListedTargets), each stream
// on a channel of its own to one of them.
//
// Every channel carries a service config that retries the idempotent unary calls (Predict,
// BatchPredict, GetModelInfo, ListModels, health Check) on UNAVAILABLE, so a replica that dies or
// drains under a call costs a retry on another replica, not a failed call; with round_robin it
// also asks each replica's health service and sends nothing to one that is NOT_SERVING.
#ifndef TRAJPRED_CLIENT_CONNECTION_H_
#define TRAJPRED_CLIENT_CONNECTION_H_

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/time/time.h"
#include "grpcpp/grpcpp.h"

namespace trajpred::client {

// The names of the connection flags, in --help order, for every command that connects.
std::vector<std::string> ConnectionFlagNames();

class Connection {
 public:
  // From the connection flags. Every error names its flag and is the command line's fault
  // (--timeout not a positive finite duration, --tls_cert without --tls_key, a file that cannot
  // be read), so callers report it as a usage error. A plain HOST:PORT,HOST:PORT list is refused
  // (gRPC resolves no such target) unless `address_list`: the caller opens a channel to each
  // replica of ListedTargets(target()) with NewChannelTo.
  static absl::StatusOr<Connection> FromFlags(bool address_list = false);

  // A new channel (its own HTTP/2 connections: one, or with round_robin one per replica).
  std::shared_ptr<grpc::Channel> NewChannel() const;
  // A new pick_first channel to `target` (one replica of ListedTargets), with the connection's
  // credentials and service config otherwise.
  std::shared_ptr<grpc::Channel> NewChannelTo(const std::string& target) const;
  // A health probe must reach a replica that is NOT_SERVING to report it, so the probe's channel
  // does not leave such replicas out.
  void DisableClientHealthChecking() { health_checked_ = false; }
  // Sets the deadline (now + --timeout) and the token.
  void Prepare(grpc::ClientContext* ctx) const;
  // TlsHint for this connection's TLS settings.
  std::string Hint(const grpc::Status& status) const;
  // Describe(status), then the hint in parentheses when there is one.
  std::string Describe(const grpc::Status& status) const;
  const std::string& target() const { return target_; }
  // "pick_first" or "round_robin": --lb_policy, or what auto chose for the target.
  const std::string& lb_policy() const { return lb_policy_; }

 private:
  std::shared_ptr<grpc::Channel> ChannelTo(const std::string& target, absl::string_view lb_policy,
                                           bool health_checked) const;

  std::string target_;
  std::string lb_policy_;
  bool health_checked_ = true;
  bool tls_ = false;
  bool client_certificate_ = false;
  std::shared_ptr<grpc::ChannelCredentials> credentials_;
  std::string server_name_;
  std::string token_;
  absl::Duration timeout_;
};

// The load-balancing policy --lb_policy=auto takes for `target`: round_robin for a dns: name (a
// headless Service resolves to every replica) and for an ipv4:/ipv6: list of several addresses,
// pick_first for anything else (HOST:PORT, one address, unix:).
std::string AutoLbPolicy(absl::string_view target);

// The replicas `target` lists, each as a target of its own: an ipv4:/ipv6: list ("ipv4:A:P,B:Q"
// → "ipv4:A:P", "ipv4:B:Q") or HOST:PORT,HOST:PORT,… (e.g. a StatefulSet's pod names) split at
// the commas; {target} for any other target (one address, a dns: name, unix:).
std::vector<std::string> ListedTargets(absl::string_view target);

// `targets` in the order a Fisher–Yates shuffle draws from `seed` (SplitMix64, so that a seed
// gives the same order on every platform and standard library).
std::vector<std::string> ShuffledTargets(std::vector<std::string> targets, uint64_t seed);

// The service config of every channel for `lb_policy`, as JSON.
std::string ServiceConfigJson(absl::string_view lb_policy, bool health_checked);

// The name gRPC gives a status code ("NOT_FOUND"); "" for a number outside the code range.
std::string StatusCodeName(int code);

// "CODE: message" for a failed call.
std::string Describe(const grpc::Status& status);

// What to try when a call failed UNAVAILABLE with "Socket closed": all gRPC reports when a TLS
// server closes a plaintext connection (`tls` false: try --tls) and when an mTLS server closes a
// TLS connection that offered no client certificate (`client_certificate` false: try
// --tls_cert/--tls_key). "" for any other status, so that a hint never hides the real cause.
std::string TlsHint(const grpc::Status& status, bool tls, bool client_certificate);

}  // namespace trajpred::client

#endif  // TRAJPRED_CLIENT_CONNECTION_H_
