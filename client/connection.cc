#include "client/connection.h"

#include <algorithm>

#include "absl/flags/flag.h"
#include "absl/status/status.h"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "util/flags.h"

ABSL_FLAG(std::string, target, "127.0.0.1:50051",
          "server HOST:PORT, or any gRPC target URI: dns:///NAME:PORT (every address the name "
          "resolves to), ipv4:A:P,B:Q,... (a list of replicas), unix:PATH");
ABSL_FLAG(std::string, lb_policy, "auto",
          "how calls spread over the target's addresses: round_robin, pick_first, or auto "
          "(round_robin for dns: targets and ipv4:/ipv6: lists of several addresses, pick_first "
          "otherwise)");
ABSL_FLAG(bool, tls, false,
          "connect with TLS (the server verified against the system roots or --tls_ca)");
ABSL_FLAG(std::string, tls_ca, "", "PEM CA bundle to verify the server with (implies --tls)");
ABSL_FLAG(std::string, tls_cert, "",
          "PEM client certificate for mTLS (implies --tls; needs --tls_key)");
ABSL_FLAG(std::string, tls_key, "", "PEM private key of --tls_cert");
ABSL_FLAG(std::string, tls_server_name, "",
          "expected name in the server's certificate, if not the target's host");
ABSL_FLAG(std::string, token_file, "",
          "file holding the bearer token to send ('authorization: Bearer <token>')");
ABSL_FLAG(absl::Duration, timeout, absl::Seconds(10), "per-call deadline, e.g. 10s or 500ms");

namespace trajpred::client {
namespace {

// Retries of a call that failed UNAVAILABLE (its replica died, drained or refused the
// connection; the server computed nothing it kept). Five attempts is gRPC's cap; the backoff
// (50 ms, then doubling to at most 500 ms, each jittered) lets a killed replica's connection be
// seen as broken so the retry goes to another one, and keeps the worst case of four retries
// (about 0.75 s) well inside the default 10 s deadline. No retry throttling: one replica's death
// fails every call in flight on it at once, which a token bucket would count as an outage.
constexpr char kRetryPolicy[] =
    R"("retryPolicy": {"maxAttempts": 5, "initialBackoff": "0.05s", "maxBackoff": "0.5s", )"
    R"("backoffMultiplier": 2, "retryableStatusCodes": ["UNAVAILABLE"]})";

// A replica that went away is tried again at most this long after its last failed connect
// (gRPC's default grows to 120 s, which would leave a replica restarted by a rolling update idle
// for minutes in a long-lived client).
constexpr int kMaxReconnectBackoffMs = 2000;

// The service the round_robin channel's health watch asks about: the one the calls go to.
constexpr char kHealthService[] = "trajpred.v1.TrajectoryPredictor";

// How many addresses an ipv4:/ipv6: target lists (0 for any other scheme).
int ListedAddresses(absl::string_view target) {
  if (!absl::StartsWith(target, "ipv4:") && !absl::StartsWith(target, "ipv6:")) return 0;
  return 1 + static_cast<int>(std::count(target.begin(), target.end(), ','));
}

}  // namespace

std::vector<std::string> ConnectionFlagNames() {
  return {"target",  "lb_policy",       "tls",        "tls_ca", "tls_cert",
          "tls_key", "tls_server_name", "token_file", "timeout"};
}

std::string AutoLbPolicy(absl::string_view target) {
  if (absl::StartsWith(target, "dns:") || ListedAddresses(target) > 1) return "round_robin";
  return "pick_first";
}

std::string ServiceConfigJson(absl::string_view lb_policy, bool health_checked) {
  std::string health;
  if (health_checked) {
    health = absl::StrFormat(R"("healthCheckConfig": {"serviceName": "%s"}, )", kHealthService);
  }
  return absl::StrFormat(R"({"loadBalancingConfig": [{"%s": {}}], %s"methodConfig": [{"name": [)"
                         R"({"service": "trajpred.v1.TrajectoryPredictor"}, )"
                         R"({"service": "grpc.health.v1.Health", "method": "Check"}], %s}]})",
                         lb_policy, health, kRetryPolicy);
}

std::vector<std::string> ListedTargets(absl::string_view target) {
  std::vector<std::string> out;
  absl::string_view scheme;
  if (absl::StartsWith(target, "ipv4:") || absl::StartsWith(target, "ipv6:")) {
    scheme = target.substr(0, 5);
    target.remove_prefix(5);
  } else if (!absl::StrContains(target, ',') || absl::StrContains(target, '/') ||
             absl::StartsWith(target, "unix") || absl::StartsWith(target, "dns:") ||
             absl::StartsWith(target, "vsock:")) {
    return {std::string(target)};  // one HOST:PORT, or a URI of another scheme
  }
  for (absl::string_view address : absl::StrSplit(target, ',', absl::SkipEmpty())) {
    out.push_back(absl::StrCat(scheme, address));
  }
  return out;
}

std::vector<std::string> ShuffledTargets(std::vector<std::string> targets, uint64_t seed) {
  uint64_t state = seed;
  auto next = [&state] {  // SplitMix64
    uint64_t z = (state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  };
  for (size_t i = targets.size(); i > 1; --i) {
    std::swap(targets[i - 1], targets[next() % i]);
  }
  return targets;
}

absl::StatusOr<Connection> Connection::FromFlags(bool address_list) {
  Connection c;
  c.target_ = absl::GetFlag(FLAGS_target);
  if (c.target_.empty()) return absl::InvalidArgumentError("--target must not be empty");
  if (!address_list && ListedTargets(c.target_).size() > 1 && ListedAddresses(c.target_) == 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        "--target '", c.target_,
        "': a HOST:PORT,HOST:PORT list is for replay; list addresses as ipv4:A:P,B:Q or use a "
        "dns: name"));
  }
  c.lb_policy_ = absl::GetFlag(FLAGS_lb_policy);
  if (c.lb_policy_ == "auto") {
    c.lb_policy_ = AutoLbPolicy(c.target_);
  } else if (c.lb_policy_ != "round_robin" && c.lb_policy_ != "pick_first") {
    return absl::InvalidArgumentError(absl::StrCat(
        "--lb_policy must be auto, round_robin or pick_first, got '", c.lb_policy_, "'"));
  }
  c.timeout_ = absl::GetFlag(FLAGS_timeout);
  if (c.timeout_ <= absl::ZeroDuration() || c.timeout_ == absl::InfiniteDuration()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "--timeout must be a positive finite duration, got ", absl::FormatDuration(c.timeout_)));
  }
  const std::string ca_path = absl::GetFlag(FLAGS_tls_ca);
  const std::string cert_path = absl::GetFlag(FLAGS_tls_cert);
  const std::string key_path = absl::GetFlag(FLAGS_tls_key);
  if (cert_path.empty() != key_path.empty()) {
    return absl::InvalidArgumentError("mTLS needs both --tls_cert and --tls_key");
  }
  if (absl::GetFlag(FLAGS_tls) || !ca_path.empty() || !cert_path.empty()) {
    grpc::SslCredentialsOptions ssl;
    if (!ca_path.empty()) {
      absl::StatusOr<std::string> ca = ReadFlagFile("tls_ca", ca_path);
      if (!ca.ok()) return ca.status();
      ssl.pem_root_certs = *std::move(ca);
    }
    if (!cert_path.empty()) {
      absl::StatusOr<std::string> cert = ReadFlagFile("tls_cert", cert_path);
      if (!cert.ok()) return cert.status();
      absl::StatusOr<std::string> key = ReadFlagFile("tls_key", key_path);
      if (!key.ok()) return key.status();
      ssl.pem_cert_chain = *std::move(cert);
      ssl.pem_private_key = *std::move(key);
    }
    c.tls_ = true;
    c.client_certificate_ = !cert_path.empty();
    c.credentials_ = grpc::SslCredentials(ssl);
    c.server_name_ = absl::GetFlag(FLAGS_tls_server_name);
  } else {
    c.credentials_ = grpc::InsecureChannelCredentials();
  }
  if (const std::string path = absl::GetFlag(FLAGS_token_file); !path.empty()) {
    absl::StatusOr<std::string> token = ReadFlagFile("token_file", path);
    if (!token.ok()) return token.status();
    c.token_ = std::string(absl::StripAsciiWhitespace(*token));
    if (c.token_.empty()) return absl::InvalidArgumentError("--token_file: the file is empty");
  }
  return c;
}

std::shared_ptr<grpc::Channel> Connection::NewChannel() const {
  return ChannelTo(target_, lb_policy_, health_checked_);
}

std::shared_ptr<grpc::Channel> Connection::NewChannelTo(const std::string& target) const {
  // pick_first does not watch health; a draining replica refuses new streams instead.
  return ChannelTo(target, "pick_first", /*health_checked=*/false);
}

std::shared_ptr<grpc::Channel> Connection::ChannelTo(const std::string& target,
                                                     absl::string_view lb_policy,
                                                     bool health_checked) const {
  grpc::ChannelArguments channel_args;
  channel_args.SetInt("grpc.use_local_subchannel_pool", 1);
  channel_args.SetMaxReceiveMessageSize(64 << 20);
  channel_args.SetMaxSendMessageSize(64 << 20);
  channel_args.SetInt(GRPC_ARG_ENABLE_RETRIES, 1);
  // A call can be retried only while its request is still buffered: as large as a request may be.
  channel_args.SetInt(GRPC_ARG_PER_RPC_RETRY_BUFFER_SIZE, 64 << 20);
  channel_args.SetInt(GRPC_ARG_MAX_RECONNECT_BACKOFF_MS, kMaxReconnectBackoffMs);
  channel_args.SetServiceConfigJSON(ServiceConfigJson(lb_policy, health_checked));
  if (!server_name_.empty()) channel_args.SetSslTargetNameOverride(server_name_);
  return grpc::CreateCustomChannel(target, credentials_, channel_args);
}

void Connection::Prepare(grpc::ClientContext* ctx) const {
  ctx->set_deadline(absl::ToChronoTime(absl::Now() + timeout_));
  if (!token_.empty()) ctx->AddMetadata("authorization", "Bearer " + token_);
}

std::string Connection::Hint(const grpc::Status& status) const {
  return TlsHint(status, tls_, client_certificate_);
}

std::string Connection::Describe(const grpc::Status& status) const {
  const std::string hint = Hint(status);
  return hint.empty() ? client::Describe(status)
                      : absl::StrCat(client::Describe(status), " (", hint, ")");
}

std::string StatusCodeName(int code) {
  // absl::StatusCode has gRPC's numbering and spelling.
  return absl::StatusCodeToString(static_cast<absl::StatusCode>(code));
}

std::string Describe(const grpc::Status& status) {
  std::string name = StatusCodeName(status.error_code());
  return absl::StrCat(name.empty() ? absl::StrCat("code ", status.error_code()) : name, ": ",
                      status.error_message());
}

std::string TlsHint(const grpc::Status& status, bool tls, bool client_certificate) {
  if (status.error_code() != grpc::StatusCode::UNAVAILABLE ||
      !absl::StrContains(status.error_message(), "Socket closed")) {
    return "";
  }
  if (!tls) {
    return "if the server serves TLS, try --tls, with --tls_ca CA.pem when its certificate is "
           "not signed by a system root";
  }
  if (!client_certificate) {
    return "if the server requires client certificates (mTLS), try --tls_cert CERT.pem "
           "--tls_key KEY.pem";
  }
  return "if the server requires client certificates (mTLS), check that --tls_cert is signed by "
         "the CA it trusts";
}

}  // namespace trajpred::client
