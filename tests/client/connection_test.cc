// AutoLbPolicy, the policy --lb_policy=auto takes: round_robin where the target names several
// replicas (a dns: name, an ipv4:/ipv6: list of more than one address), pick_first otherwise;
// ListedTargets and ShuffledTargets, the replicas of a list and the order a client takes them in;
// TlsHint, what a client says to try when a TLS mismatch shows only as "Socket closed".
#include "client/connection.h"

#include <algorithm>
#include <map>
#include <string>
#include <vector>

#include "gmock/gmock.h"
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

TEST(ListedTargetsTest, AListIsSplitIntoOneTargetPerReplica) {
  using ::testing::ElementsAre;
  EXPECT_THAT(ListedTargets("ipv4:127.0.0.1:50051,127.0.0.2:50052"),
              ElementsAre("ipv4:127.0.0.1:50051", "ipv4:127.0.0.2:50052"));
  EXPECT_THAT(ListedTargets("ipv6:[::1]:1,[::1]:2"), ElementsAre("ipv6:[::1]:1", "ipv6:[::1]:2"));
  // A StatefulSet's pods by name, or addresses without a scheme.
  EXPECT_THAT(
      ListedTargets("trajpred-0.trajpred-headless:50051,trajpred-1.trajpred-headless:50051"),
      ElementsAre("trajpred-0.trajpred-headless:50051", "trajpred-1.trajpred-headless:50051"));
  EXPECT_THAT(ListedTargets("127.0.0.1:1,127.0.0.2:2,127.0.0.3:3"),
              ElementsAre("127.0.0.1:1", "127.0.0.2:2", "127.0.0.3:3"));
  // Anything else is one target.
  for (const char* one :
       {"127.0.0.1:50051", "ipv4:127.0.0.1:50051", "dns:///trajpred-headless:50051",
        "unix:/run/a,b.sock", "unix:a,b", "dns:a:1,b:2"}) {
    EXPECT_THAT(ListedTargets(one), ElementsAre(one)) << one;
  }
}

TEST(ShuffledTargetsTest, ASeedGivesOnePermutationAndSeedsSpreadTheFirstReplica) {
  const std::vector<std::string> listed = {"a", "b", "c"};
  EXPECT_EQ(ShuffledTargets(listed, 7), ShuffledTargets(listed, 7));
  // The order of a seed is fixed on every platform (SplitMix64, not the standard library's
  // distributions): clients started with the same seed meet the same replica first.
  EXPECT_EQ(ShuffledTargets(listed, 0), (std::vector<std::string>{"c", "a", "b"}));
  EXPECT_EQ(ShuffledTargets(listed, 5), (std::vector<std::string>{"b", "a", "c"}));
  std::map<std::string, int> first;
  for (uint64_t seed = 0; seed < 600; ++seed) {
    std::vector<std::string> order = ShuffledTargets(listed, seed);
    ++first[order[0]];
    std::sort(order.begin(), order.end());
    ASSERT_EQ(order, listed) << "not a permutation for seed " << seed;
  }
  for (const std::string& t : listed) {
    EXPECT_GT(first[t], 150) << t << " came first " << first[t] << " times of 600";
    EXPECT_LT(first[t], 250) << t << " came first " << first[t] << " times of 600";
  }
  EXPECT_TRUE(ShuffledTargets({}, 1).empty());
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
