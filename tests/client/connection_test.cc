// AutoLbPolicy, the policy --lb_policy=auto takes: round_robin where the target names several
// replicas (a dns: name, an ipv4:/ipv6: list of more than one address), pick_first otherwise;
// TlsHint, what a client says to try when a TLS mismatch shows only as "Socket closed".
#include "client/connection.h"

#include "gtest/gtest.h"

namespace trajpred::client {
namespace {

TEST(AutoLbPolicyTest, RoundRobinOnlyWhereTheTargetNamesSeveralReplicas) {
  const struct {
    const char* target;
    const char* policy;
  } cases[] = {
      // A dns: name: a headless Service resolves to every replica.
      {"dns:///trajpred-headless:50051", "round_robin"},
      {"dns://8.8.8.8/trajpred.example:50051", "round_robin"},
      {"dns:trajpred:50051", "round_robin"},
      // Lists of several addresses.
      {"ipv4:127.0.0.1:50051,127.0.0.2:50051", "round_robin"},
      {"ipv4:10.0.0.1:1,10.0.0.2:1,10.0.0.3:1", "round_robin"},
      {"ipv6:[::1]:50051,[::1]:50052", "round_robin"},
      // One address.
      {"ipv4:127.0.0.1:50051", "pick_first"},
      {"ipv6:[::1]:50051", "pick_first"},
      {"127.0.0.1:50051", "pick_first"},
      {"trajpred.example:50051", "pick_first"},
      {"unix:/run/trajpred.sock", "pick_first"},
      // A comma makes a list only after ipv4:/ipv6:, and dns: counts only as the scheme.
      {"unix:/run/a,b.sock", "pick_first"},
      {"dnsname:50051", "pick_first"},
      {"mydns:///name:50051", "pick_first"},
  };
  for (const auto& c : cases) EXPECT_EQ(AutoLbPolicy(c.target), c.policy) << c.target;
}

TEST(TlsHintTest, OnlyASocketClosedUnavailableGetsAHintFittingTheClientsTls) {
  // gRPC 1.51's message for a plaintext client at a TLS server, and for a client without a
  // certificate at an mTLS server.
  const grpc::Status closed(grpc::StatusCode::UNAVAILABLE,
                            "failed to connect to all addresses; last error: UNAVAILABLE: "
                            "ipv4:127.0.0.1:50051: Socket closed");
  EXPECT_NE(TlsHint(closed, /*tls=*/false, false).find("try --tls,"), std::string::npos);
  EXPECT_NE(TlsHint(closed, /*tls=*/true, /*client_certificate=*/false).find("try --tls_cert"),
            std::string::npos);
  EXPECT_NE(TlsHint(closed, true, true).find("signed by the CA"), std::string::npos);
  // Any other failure is left as it is: a hint there would mislead.
  EXPECT_EQ(TlsHint(grpc::Status(grpc::StatusCode::UNAVAILABLE,
                                 "failed to connect to all addresses; last error: UNKNOWN: "
                                 "ipv4:127.0.0.1:50051: Failed to connect to remote host: "
                                 "Connection refused"),
                    false, false),
            "");
  EXPECT_EQ(
      TlsHint(grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED, "Socket closed"), false, false),
      "");
  EXPECT_EQ(TlsHint(grpc::Status::OK, false, false), "");
}

}  // namespace
}  // namespace trajpred::client
