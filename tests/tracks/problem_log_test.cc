#include "model/tracks/problem_log.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <string>

#include "absl/strings/str_cat.h"

namespace trajpred {
namespace {

using ::testing::ElementsAre;
using ::testing::Pair;

TEST(ProblemLogTest, StrictModeMakesTheFirstProblemTheError) {
  TrackReadReport report;
  ProblemLog log("us101.csv", /*strict=*/true, &report);
  const absl::Status s = log.Add("track_gap", 17, "gap in the track of vehicle 3");
  EXPECT_TRUE(absl::IsInvalidArgument(s)) << s;
  EXPECT_EQ(s.message(), "us101.csv:17: gap in the track of vehicle 3");
  EXPECT_TRUE(report.problem_counts.empty());
  EXPECT_TRUE(report.problems.empty());
}

TEST(ProblemLogTest, OtherwiseCountsByKindAndKeepsTheFirstMessages) {
  TrackReadReport report;
  ProblemLog log("fcd.xml", /*strict=*/false, &report);
  constexpr uint32_t kProblems = kMaxReportedProblems + 20;  // an even number
  for (uint32_t line = 1; line <= kProblems; ++line) {
    ASSERT_TRUE(log.Add(line % 2 ? "bad_field" : "repeated_row", line, "what").ok());
  }
  EXPECT_THAT(report.problem_counts,
              ElementsAre(Pair("bad_field", kProblems / 2), Pair("repeated_row", kProblems / 2)));
  ASSERT_EQ(report.problems.size(), kMaxReportedProblems);
  EXPECT_EQ(report.problems.front(), "fcd.xml:1: what");
  EXPECT_EQ(report.problems.back(), absl::StrCat("fcd.xml:", kMaxReportedProblems, ": what"));
}

}  // namespace
}  // namespace trajpred
