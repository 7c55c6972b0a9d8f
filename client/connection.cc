#include "client/connection.h"

#include <chrono>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "util/file_io.h"
#include "model/weights/safetensors.h"

namespace trajpred::client {
namespace {

constexpr const char* kCodeNames[] = {
    "OK",        "CANCELLED",      "UNKNOWN",           "INVALID_ARGUMENT",   "DEADLINE_EXCEEDED",
    "NOT_FOUND", "ALREADY_EXISTS", "PERMISSION_DENIED", "RESOURCE_EXHAUSTED", "FAILED_PRECONDITION",
    "ABORTED",   "OUT_OF_RANGE",   "UNIMPLEMENTED",     "INTERNAL",           "UNAVAILABLE",
    "DATA_LOSS", "UNAUTHENTICATED"};

absl::StatusOr<std::string> ReadFlagFile(const Args& args, const char* flag) {
  absl::StatusOr<std::string> bytes = ReadFileBytes(args.Get(flag));
  if (!bytes.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("--", flag, ": ", bytes.status().message()));
  }
  return bytes;
}

}  // namespace

std::vector<FlagSpec> ConnectionFlags() {
  return {
      {"target", "server HOST:PORT", "127.0.0.1:50051"},
      {"tls", "connect with TLS (server verified against the system roots or --tls_ca)", "", false,
       true},
      {"tls_ca", "PEM CA bundle to verify the server with (implies --tls)", ""},
      {"tls_cert", "PEM client certificate for mTLS (implies --tls; needs --tls_key)", ""},
      {"tls_key", "PEM private key of --tls_cert", ""},
      {"tls_server_name", "expected name in the server's certificate, if not the target host", ""},
      {"token_file", "file holding the bearer token to send ('authorization: Bearer <token>')", ""},
      {"timeout", "per-call deadline in seconds", "10"},
  };
}

absl::StatusOr<Connection> Connection::FromArgs(const Args& args) {
  Connection c;
  c.target_ = args.Get("target");
  absl::StatusOr<double> timeout = args.GetDouble("timeout");
  if (!timeout.ok()) return timeout.status();
  if (*timeout <= 0) return absl::InvalidArgumentError("--timeout must be positive");
  c.timeout_s_ = *timeout;
  const bool tls = args.Get("tls") == "true" || args.Has("tls_ca") || args.Has("tls_cert");
  if (tls) {
    grpc::SslCredentialsOptions ssl;
    if (args.Has("tls_ca")) {
      absl::StatusOr<std::string> ca = ReadFlagFile(args, "tls_ca");
      if (!ca.ok()) return ca.status();
      ssl.pem_root_certs = *ca;
    }
    if (args.Has("tls_cert") != args.Has("tls_key")) {
      return absl::InvalidArgumentError("mTLS needs both --tls_cert and --tls_key");
    }
    if (args.Has("tls_cert")) {
      absl::StatusOr<std::string> cert = ReadFlagFile(args, "tls_cert");
      absl::StatusOr<std::string> key = ReadFlagFile(args, "tls_key");
      if (!cert.ok()) return cert.status();
      if (!key.ok()) return key.status();
      ssl.pem_cert_chain = *cert;
      ssl.pem_private_key = *key;
    }
    c.credentials_ = grpc::SslCredentials(ssl);
    c.server_name_ = args.Get("tls_server_name");
  } else {
    c.credentials_ = grpc::InsecureChannelCredentials();
  }
  if (args.Has("token_file")) {
    absl::StatusOr<std::string> token = ReadFlagFile(args, "token_file");
    if (!token.ok()) return token.status();
    c.token_ = std::string(absl::StripAsciiWhitespace(*token));
  }
  return c;
}

std::shared_ptr<grpc::Channel> Connection::NewChannel() const {
  grpc::ChannelArguments channel_args;
  channel_args.SetInt("grpc.use_local_subchannel_pool", 1);
  channel_args.SetMaxReceiveMessageSize(64 << 20);
  channel_args.SetMaxSendMessageSize(64 << 20);
  if (!server_name_.empty()) channel_args.SetSslTargetNameOverride(server_name_);
  return grpc::CreateCustomChannel(target_, credentials_, channel_args);
}

void Connection::Prepare(grpc::ClientContext* ctx) const {
  ctx->set_deadline(std::chrono::system_clock::now() +
                    std::chrono::microseconds(static_cast<int64_t>(timeout_s_ * 1e6)));
  if (!token_.empty()) ctx->AddMetadata("authorization", "Bearer " + token_);
}

std::string Describe(const grpc::Status& status) {
  const int code = status.error_code();
  const char* name = code >= 0 && code <= 16 ? kCodeNames[code] : "UNKNOWN";
  return absl::StrCat(name, ": ", status.error_message());
}

}  // namespace trajpred::client
