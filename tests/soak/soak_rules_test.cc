// The soak's pass/fail rules on made-up inputs: the growth rule, which call codes are allowed
// when, and the counters read from the metrics text.
#include <vector>

#include "gtest/gtest.h"
#include "tests/soak/soak_growth.h"
#include "tests/soak/soak_metrics.h"
#include "tests/soak/soak_tally.h"

namespace trajpred::soak {
namespace {

// n samples at a steady level, then `late` from index `from` on.
std::vector<ProcStats> Series(int n, ProcStats level, int from, ProcStats late) {
  std::vector<ProcStats> v(n, level);
  for (int i = from; i < n; ++i) v[i] = late;
  return v;
}

GrowthCheck Find(const std::vector<GrowthCheck>& checks, const std::string& resource) {
  for (const GrowthCheck& c : checks) {
    if (c.resource == resource) return c;
  }
  ADD_FAILURE() << "no check of " << resource;
  return {};
}

TEST(SoakGrowthTest, SteadyPasses) {
  auto checks = CheckGrowth(Series(20, {100000, 30, 20}, 0, {}), GrowthBounds());
  ASSERT_TRUE(checks.ok()) << checks.status();
  ASSERT_EQ(checks->size(), 3u);
  for (const GrowthCheck& c : *checks) EXPECT_TRUE(c.ok) << c.resource;
}

TEST(SoakGrowthTest, WarmUpInTheFirstQuarterIsIgnored) {
  std::vector<ProcStats> v = Series(20, {300000, 40, 30}, 0, {});
  for (int i = 0; i < 5; ++i) v[i] = {10000, 5, 3};
  auto checks = CheckGrowth(v, GrowthBounds());
  ASSERT_TRUE(checks.ok()) << checks.status();
  for (const GrowthCheck& c : *checks) EXPECT_TRUE(c.ok) << c.resource;
}

TEST(SoakGrowthTest, RssBoundIsTheLargerOfPercentAndMegabytes) {
  GrowthBounds b;  // 10 % or 20 MiB
  // 100 MB early: 20 MiB is the larger bound; +20 MiB passes, +20 MiB + 1 kB fails.
  auto at = [&](int64_t early_kb, int64_t late_kb) {
    auto c = CheckGrowth(Series(20, {early_kb, 10, 10}, 15, {late_kb, 10, 10}), b);
    EXPECT_TRUE(c.ok());
    return Find(*c, "RSS kB");
  };
  EXPECT_TRUE(at(100000, 100000 + 20480).ok);
  EXPECT_FALSE(at(100000, 100000 + 20481).ok);
  // 1 GB early: 10 % (about 100 MB) is the larger bound.
  EXPECT_EQ(at(1000000, 1000000).allowed, 100000);
  EXPECT_TRUE(at(1000000, 1090000).ok);
  EXPECT_FALSE(at(1000000, 1100001).ok);
}

TEST(SoakGrowthTest, FdsAndThreadsHaveFixedBounds) {
  auto c = CheckGrowth(Series(20, {100000, 30, 20}, 15, {100000, 46, 28}), GrowthBounds());
  ASSERT_TRUE(c.ok());
  EXPECT_TRUE(Find(*c, "fds").ok);
  EXPECT_TRUE(Find(*c, "threads").ok);
  c = CheckGrowth(Series(20, {100000, 30, 20}, 15, {100000, 47, 29}), GrowthBounds());
  ASSERT_TRUE(c.ok());
  EXPECT_FALSE(Find(*c, "fds").ok);
  EXPECT_FALSE(Find(*c, "threads").ok);
  EXPECT_EQ(Find(*c, "fds").late - Find(*c, "fds").early, 17);
}

TEST(SoakGrowthTest, OneHighSampleDoesNotDecide) {
  std::vector<ProcStats> v = Series(20, {100000, 30, 20}, 0, {});
  v[19] = {900000, 300, 200};
  auto c = CheckGrowth(v, GrowthBounds());
  ASSERT_TRUE(c.ok());
  for (const GrowthCheck& g : *c) EXPECT_TRUE(g.ok) << g.resource;
}

TEST(SoakGrowthTest, TooFewSamplesIsAnError) {
  auto c = CheckGrowth(Series(kMinGrowthSamples - 1, {1, 1, 1}, 0, {}), GrowthBounds());
  EXPECT_EQ(c.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_TRUE(CheckGrowth(Series(kMinGrowthSamples, {1, 1, 1}, 0, {}), GrowthBounds()).ok());
}

TEST(SoakTallyTest, OverloadCodesAreAllowedAndNothingElse) {
  const CallContext running;
  const CallContext draining{true, false};
  const CallContext cancelled{false, true};
  EXPECT_TRUE(IsAllowed(grpc::StatusCode::OK, running));
  EXPECT_TRUE(IsAllowed(grpc::StatusCode::RESOURCE_EXHAUSTED, running));
  EXPECT_FALSE(IsAllowed(grpc::StatusCode::UNAVAILABLE, running));
  EXPECT_TRUE(IsAllowed(grpc::StatusCode::UNAVAILABLE, draining));
  EXPECT_FALSE(IsAllowed(grpc::StatusCode::CANCELLED, running));
  EXPECT_FALSE(IsAllowed(grpc::StatusCode::CANCELLED, draining));
  EXPECT_TRUE(IsAllowed(grpc::StatusCode::CANCELLED, cancelled));
  for (grpc::StatusCode code : {grpc::StatusCode::DEADLINE_EXCEEDED, grpc::StatusCode::INTERNAL,
                                grpc::StatusCode::INVALID_ARGUMENT, grpc::StatusCode::UNKNOWN}) {
    EXPECT_FALSE(IsAllowed(code, draining)) << CodeName(code);
    EXPECT_FALSE(IsAllowed(code, cancelled)) << CodeName(code);
  }
}

TEST(SoakTallyTest, CountsEveryOutcomeAndKeepsTheFirstOfEachFailure) {
  Tally t;
  t.Record("Predict", grpc::StatusCode::OK, {});
  t.Record("Predict", grpc::StatusCode::OK, {});
  for (int i = 0; i < 5; ++i) t.Record("Predict", grpc::StatusCode::INTERNAL, {}, "boom");
  t.Record("Predict", grpc::StatusCode::UNAVAILABLE, {true, false}, "shutting down");
  t.Fail("reload", "none refused");
  EXPECT_EQ(t.failures(), 6);
  EXPECT_EQ((t.counts().at({"Predict", 0})), 2);
  EXPECT_EQ((t.counts().at({"Predict", 13})), 5);
  ASSERT_EQ(t.kept_failures().size(), 2u);
  EXPECT_EQ(t.kept_failures()[0], "Predict: INTERNAL: boom");
  EXPECT_EQ(t.kept_failures()[1], "reload: none refused");
}

// gRPC's port-close cancels pass only when the server's drain line shows no call a handler saw
// was lost.
TEST(SoakTallyTest, CancelsDuringTheDrainPassOnlyWithACleanDrainLine) {
  const CallContext draining{true, false};
  const std::string clean =
      "2026-12-21T21:05:45.682Z drain_started in_flight=1\n"
      "2026-12-21T21:05:45.746Z drained calls_started=42768 calls_finished=42768 calls_cut=0 "
      "streams_open_at_drain=4\n";
  const std::string cut =
      "2026-12-21T21:05:45.746Z drained calls_started=10 calls_finished=9 calls_cut=1\n";
  for (const auto& [log, failures] :
       std::vector<std::pair<std::string, int>>{{clean, 0}, {cut, 1}, {"no drain line\n", 1}}) {
    Tally t;
    t.Record("BatchPredict", grpc::StatusCode::CANCELLED, draining, "CANCELLED");
    t.Record("Predict", grpc::StatusCode::CANCELLED, draining, "CANCELLED");
    EXPECT_EQ(t.failures(), 0);
    EXPECT_EQ(t.drain_cancels(), 2);
    t.SettleDrainCancels(log);
    EXPECT_EQ(t.failures(), failures) << log;
    if (failures > 0) {
      ASSERT_EQ(t.kept_failures().size(), 1u);
      EXPECT_NE(t.kept_failures()[0].find("2 calls ended CANCELLED during the drain"),
                std::string::npos);
    }
  }
  // Before SIGTERM a CANCELLED the soak did not ask for fails at once.
  Tally t;
  t.Record("Predict", grpc::StatusCode::CANCELLED, CallContext{});
  EXPECT_EQ(t.failures(), 1);
  EXPECT_EQ(t.drain_cancels(), 0);
}

TEST(SoakMetricsTest, SumsTheNamedMetricsSamplesWithTheLabel) {
  const char* text =
      "# HELP trajpred_model_reloads_total Weights files loaded\n"
      "# TYPE trajpred_model_reloads_total counter\n"
      "trajpred_model_reloads_total{model=\"a\",result=\"ok\"} 7\n"
      "trajpred_model_reloads_total{model=\"b\",result=\"ok\"} 2\n"
      "trajpred_model_reloads_total{model=\"a\",result=\"refused\"} 3\n"
      "trajpred_model_reloads_total_extra{result=\"ok\"} 100\n"
      "trajpred_queued_scenes 4\n";
  EXPECT_EQ(SumSamples(text, "trajpred_model_reloads_total", "result=\"ok\""), 9);
  EXPECT_EQ(SumSamples(text, "trajpred_model_reloads_total", "result=\"refused\""), 3);
  EXPECT_EQ(SumSamples(text, "trajpred_model_reloads_total", ""), 12);
  EXPECT_EQ(SumSamples(text, "trajpred_queued_scenes", ""), 4);
  EXPECT_EQ(SumSamples(text, "trajpred_missing", ""), 0);
}

}  // namespace
}  // namespace trajpred::soak
