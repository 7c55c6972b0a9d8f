#include "util/version.h"

#include "absl/strings/match.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace trajpred {
namespace {

TEST(Version, LineNamesProgramVersionAndCommit) {
  EXPECT_EQ(ProjectVersion(), "0.1.0");
  const std::string line = VersionLine("trajpred-x");
  EXPECT_THAT(line, ::testing::StartsWith("trajpred-x 0.1.0 (commit "));
  // A checkout's commit is 40 hex digits, possibly marked dirty; "unknown" outside one.
  EXPECT_THAT(std::string(GitCommit()), ::testing::MatchesRegex("([0-9a-f]{40}(-dirty)?|unknown)"));
}

}  // namespace
}  // namespace trajpred
