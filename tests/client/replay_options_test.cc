#include "client/replay_options.h"

#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace trajpred::client {
namespace {

using ::testing::HasSubstr;

TEST(ReplayRateTest, ParsesEveryForm) {
  const ReplayRate default_rate;
  EXPECT_FALSE(default_rate.lockstep());
  EXPECT_EQ(default_rate.speedup(), 1);
  EXPECT_EQ(default_rate.text(), "1x");

  absl::StatusOr<ReplayRate> rate = ReplayRate::Parse("2.5x");
  ASSERT_TRUE(rate.ok()) << rate.status();
  EXPECT_FALSE(rate->lockstep());
  EXPECT_EQ(rate->speedup(), 2.5);
  EXPECT_EQ(rate->text(), "2.5x");
  rate = ReplayRate::Parse("max");
  ASSERT_TRUE(rate.ok()) << rate.status();
  EXPECT_FALSE(rate->lockstep());
  EXPECT_EQ(rate->speedup(), 0);
  rate = ReplayRate::Parse("lockstep");
  ASSERT_TRUE(rate.ok()) << rate.status();
  EXPECT_TRUE(rate->lockstep());
  EXPECT_EQ(rate->speedup(), 0);
  EXPECT_EQ(ReplayRate::Parse("0.001x")->speedup(), 0.001);
  EXPECT_EQ(ReplayRate::Parse("1000000x")->speedup(), 1e6);
}

// N outside 0.001–1000000 would make the send schedule unrepresentable (or mean max).
TEST(ReplayRateTest, RefusesAnythingElseNamingTheFlag) {
  for (const char* text : {"", "x", "fast", "2", "0x", "0.0009x", "1000001x", "1e-300x", "infx",
                           "nanx", "-1x", "2xx", "Lockstep"}) {
    const absl::StatusOr<ReplayRate> rate = ReplayRate::Parse(text);
    ASSERT_FALSE(rate.ok()) << text;
    EXPECT_EQ(rate.status().message(),
              std::string("--rate '") + text +
                  "' is not 1x, Nx (N from 0.001 to 1000000), max or lockstep");
  }
}

TEST(ParseFrameRangeTest, ParsesAToBAndEmptyAsTheWholePeriod) {
  absl::StatusOr<std::optional<FrameRange>> range = ParseFrameRange("");
  ASSERT_TRUE(range.ok());
  EXPECT_FALSE(range->has_value());
  range = ParseFrameRange("8-200");
  ASSERT_TRUE(range.ok() && range->has_value());
  EXPECT_EQ((*range)->first, 8);
  EXPECT_EQ((*range)->last, 200);
  EXPECT_EQ((*range)->size(), 193);
  for (const char* text : {"8", "8-", "-8", "a-b", "1-2-3", "1-99999999999"}) {
    range = ParseFrameRange(text);
    ASSERT_FALSE(range.ok()) << text;
    EXPECT_EQ(range.status().message(),
              std::string("--frames '") + text + "' is not A-B with A <= B");
  }
}

TEST(ParseProgressTest, AutoIsOnOnlyOnATerminal) {
  EXPECT_EQ(*ParseProgress("auto", true), ProgressStyle::kInPlace);
  EXPECT_EQ(*ParseProgress("auto", false), ProgressStyle::kNone);
  EXPECT_EQ(*ParseProgress("on", true), ProgressStyle::kInPlace);
  EXPECT_EQ(*ParseProgress("on", false), ProgressStyle::kLines);
  EXPECT_EQ(*ParseProgress("off", true), ProgressStyle::kNone);
  EXPECT_EQ(ParseProgress("yes", false).status().message(),
            "--progress 'yes' is not auto, on or off");
}

ReplayOptions Valid() {
  ReplayOptions o;
  o.input.ngsim = "road.csv";
  return o;
}

TEST(ReplayOptionsTest, TheDefaultsWithAFileAreValid) {
  EXPECT_TRUE(Valid().Validate().ok()) << Valid().Validate();
  ReplayOptions sumo;
  sumo.input.sumo_fcd = "fcd.xml";
  EXPECT_TRUE(sumo.Validate().ok()) << sumo.Validate();
  ReplayOptions edges = Valid();
  edges.frames = FrameRange{5, 5};
  edges.reconnects = 1000;
  edges.input.sumo_lane_width = 10;
  edges.input.period = 3;
  EXPECT_TRUE(edges.Validate().ok()) << edges.Validate();
  edges.reconnects = 0;
  edges.input.sumo_lane_width = 1;
  EXPECT_TRUE(edges.Validate().ok()) << edges.Validate();
}

TEST(ReplayOptionsTest, ValidateNamesTheFlagOutOfRange) {
  std::vector<std::pair<ReplayOptions, std::string>> cases;
  cases.push_back({ReplayOptions(), "--ngsim FILE or --sumo_fcd FILE is required"});
  ReplayOptions o = Valid();
  o.input.sumo_fcd = "fcd.xml";
  cases.push_back({o, "--ngsim and --sumo_fcd exclude each other"});
  o = Valid();
  o.input.sumo_lane_width = 0.5;
  cases.push_back({o, "--sumo_lane_width must be between 1 and 10 m, got 0.5"});
  o.input.sumo_lane_width = std::nan("");
  cases.push_back({o, "--sumo_lane_width must be between 1 and 10 m, got nan"});
  o = Valid();
  o.input.sumo_median_y = -INFINITY;
  cases.push_back({o, "--sumo_median_y must be finite"});
  o = Valid();
  o.input.period = -2;
  cases.push_back({o, "--period must be >= 0, got -2"});
  o = Valid();
  o.frames = FrameRange{9, 3};
  cases.push_back({o, "--frames '9-3' is not A-B with A <= B"});
  o = Valid();
  o.reconnects = -1;
  cases.push_back({o, "--reconnects must be between 0 and 1000, got -1"});
  o.reconnects = 1001;
  cases.push_back({o, "--reconnects must be between 0 and 1000, got 1001"});
  for (const auto& [options, message] : cases) {
    const absl::Status s = options.Validate();
    EXPECT_TRUE(absl::IsInvalidArgument(s)) << message;
    EXPECT_EQ(s.message(), message);
  }
}

TEST(ScoreOptionsTest, NeedsThePredictionsFirstThenAValidInput) {
  ScoreOptions o;
  EXPECT_EQ(o.Validate().message(), "--predictions FILE is required");
  o.predictions = "p.csv";
  EXPECT_EQ(o.Validate().message(), "--ngsim FILE or --sumo_fcd FILE is required");
  o.input.ngsim = "road.csv";
  o.input.period = -1;
  EXPECT_EQ(o.Validate().message(), "--period must be >= 0, got -1");
  o.input.period = 0;
  EXPECT_TRUE(o.Validate().ok()) << o.Validate();
}

}  // namespace
}  // namespace trajpred::client
