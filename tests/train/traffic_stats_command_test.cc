// `trajpred traffic-stats` end to end: the same traffic written as NGSIM and as SUMO FCD reads
// into the same samples (every distance 0), bounds select rows, and its errors.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "tests/tracks/synthetic_traffic.h"
#include "tests/train/trajpred_cli.h"
#include "util/file_io.h"

namespace trajpred {
namespace {

using ::testing::HasSubstr;
using testing::Slurp;

class TrafficStatsCommandTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::FreshTestDirectory();
    // Lanes 1–3 of 5 vehicles 50 ft apart, and a lane changer, for 30 s.
    std::vector<testing::SyntheticVehicle> vs = testing::Convoy(1, 1, 3, 0, 5, 50, 0, 299);
    // Not halfway between two others: a tie in |Δy| would go by id, and ids differ by source.
    vs.push_back(testing::Changer(100, 2, 3, 150, 20, 0, 299));
    ASSERT_TRUE(WriteFileAtomically(Path("real.csv"), testing::Render(vs, {})).ok());
    ASSERT_TRUE(WriteFileAtomically(Path("sim.xml"), testing::RenderFcd(vs, 0)).ok());
  }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  int Run(const std::string& args) { return testing::RunTrajpred("traffic-stats " + args, dir_); }
  std::string Inputs() const {
    return absl::StrCat("--ngsim=", Path("real.csv"), " --sumo_fcd=", Path("sim.xml"),
                        " --sumo_lane_width=", testing::kLaneWidthFt * testing::kMetresPerFoot,
                        " --lanes=1-5");
  }

  std::filesystem::path dir_;
};

TEST_F(TrafficStatsCommandTest, TheSameTrafficFromEitherSourceIsAtDistanceZero) {
  ASSERT_EQ(Run(absl::StrCat(Inputs(), " --json=", Path("t.json"))), 0) << Slurp(dir_ / "err");
  const nlohmann::json j = nlohmann::json::parse(Slurp(Path("t.json")));
  for (const auto& [name, d] : j["distances"].items()) {
    EXPECT_EQ(d["ks"].get<double>(), 0) << name;
    EXPECT_NEAR(d["wasserstein1"].get<double>(), 0, 1e-9) << name;
    EXPECT_EQ(j["real"]["measures"][name]["n"], j["simulated"]["measures"][name]["n"]) << name;
  }
  EXPECT_EQ(j["real"]["vehicles"], 16);
  EXPECT_EQ(j["real"]["rows"], 16 * 300);
  EXPECT_EQ(j["real"]["lane_changes"], 1);
  EXPECT_EQ(j["simulated"]["lane_changes"], 1);
  // 4 ft a frame: 40 ft/s.
  EXPECT_NEAR(j["real"]["measures"]["speed_m_s"]["p50"].get<double>(), 40 * 0.3048, 1e-9);
  const std::string out = Slurp(dir_ / "out");
  EXPECT_THAT(out, HasSubstr("| speed_m_s | real | 4640 |"));
  EXPECT_THAT(out, HasSubstr("| real | 16 | 4800 | 1 |"));
}

TEST_F(TrafficStatsCommandTest, BoundsSelectRowsOnEachSide) {
  ASSERT_EQ(Run(absl::StrCat(Inputs(), " --real_frames=-99 --sim_road_m=10-",
                             " --json=", Path("t.json"))),
            0)
      << Slurp(dir_ / "err");
  const nlohmann::json j = nlohmann::json::parse(Slurp(Path("t.json")));
  EXPECT_EQ(j["real"]["rows"], 16 * 100);
  EXPECT_LT(j["simulated"]["rows"].get<int>(), 16 * 300);
  EXPECT_GT(j["distances"]["speed_m_s"]["ks"].get<double>(), -1);
}

TEST_F(TrafficStatsCommandTest, ErrorsNameTheirCause) {
  EXPECT_EQ(Run(absl::StrCat("--ngsim=", Path("real.csv"))), 2);
  EXPECT_THAT(Slurp(dir_ / "err"), HasSubstr("needs --ngsim"));
  EXPECT_EQ(Run(absl::StrCat(Inputs(), " --sim_frames=9-3")), 2);
  EXPECT_THAT(Slurp(dir_ / "err"), HasSubstr("--sim_frames '9-3'"));
  EXPECT_EQ(Run(absl::StrCat(Inputs(), " --real_road_m=x-")), 2);
  EXPECT_EQ(Run(absl::StrCat(Inputs(), " --lanes=7")), 1);
  EXPECT_THAT(Slurp(dir_ / "err"), HasSubstr("no row of the real side"));
  EXPECT_EQ(Run(absl::StrCat("--ngsim=", Path("none.csv"), " --sumo_fcd=", Path("sim.xml"))), 1);
}

}  // namespace
}  // namespace trajpred
