#include "client/replay_input.h"

#include <filesystem>
#include <string>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/client/replay_traffic.h"
#include "tests/server/test_models.h"
#include "tests/tracks/synthetic_traffic.h"
#include "tests/util/gzip_testing.h"

namespace trajpred::client {
namespace {

using ::testing::HasSubstr;

class ReplayInputTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = testing::MakeTempDir("replay_input"); }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string dir_;
};

TEST_F(ReplayInputTest, ReadsThePeriodOfAnNgsimFile) {
  ReplayInput input;
  input.ngsim = dir_ + "/road.csv.gz";
  testing::WriteFile(input.ngsim, testing::Gzip(testing::StraightRoadCsv(3, 4, 99)));
  absl::StatusOr<TrackFile> file = ReadReplayInput(input);
  ASSERT_TRUE(file.ok()) << file.status();
  ASSERT_EQ(file->recordings.size(), 1u);
  EXPECT_EQ(file->recordings[0].tracks.size(), 12u);

  input.period = 1;
  file = ReadReplayInput(input);
  EXPECT_TRUE(absl::IsInvalidArgument(file.status())) << file.status();
  EXPECT_EQ(file.status().message(), "--period 1: the file holds 1 recording period(s)");
}

TEST_F(ReplayInputTest, AFileThatCannotBeReadIsNotFoundNamingTheFlag) {
  ReplayInput input;
  input.ngsim = dir_ + "/absent.csv";
  absl::StatusOr<TrackFile> file = ReadReplayInput(input);
  EXPECT_TRUE(absl::IsNotFound(file.status())) << file.status();
  EXPECT_THAT(file.status().message(), HasSubstr("--ngsim: cannot open '" + input.ngsim + "'"));
  input.ngsim.clear();
  input.sumo_fcd = dir_ + "/absent.xml";
  file = ReadReplayInput(input);
  EXPECT_TRUE(absl::IsNotFound(file.status())) << file.status();
  EXPECT_THAT(file.status().message(),
              HasSubstr("--sumo_fcd: cannot open '" + input.sumo_fcd + "'"));
}

TEST_F(ReplayInputTest, AFileWithoutTracksIsInvalid) {
  ReplayInput input;
  input.ngsim = dir_ + "/garbage.csv";
  testing::WriteFile(input.ngsim, "this is not NGSIM\n");
  const absl::StatusOr<TrackFile> file = ReadReplayInput(input);
  EXPECT_TRUE(absl::IsInvalidArgument(file.status())) << file.status();
}

TEST(ReplayedFramesTest, TheRecordingsFramesCutToTheSelection) {
  // Lane 1's vehicles over frames 10–80, lane 2's over 0–50.
  std::vector<testing::SyntheticVehicle> road = testing::Convoy(1, 1, 1, 0, 3, 50, 10, 80);
  for (const testing::SyntheticVehicle& v : testing::Convoy(4, 2, 2, 0, 3, 50, 0, 50)) {
    road.push_back(v);
  }
  const TrackFile file = testing::ParseOrDie(testing::Render(road, {}));
  const Recording& rec = file.recordings.at(0);

  absl::StatusOr<FrameRange> frames = ReplayedFrames(rec, std::nullopt);
  ASSERT_TRUE(frames.ok()) << frames.status();
  EXPECT_EQ(frames->first, 0);
  EXPECT_EQ(frames->last, 80);
  frames = ReplayedFrames(rec, FrameRange{60, 100});
  ASSERT_TRUE(frames.ok()) << frames.status();
  EXPECT_EQ(frames->first, 60);
  EXPECT_EQ(frames->last, 80);
  frames = ReplayedFrames(rec, FrameRange{-5, 3});
  ASSERT_TRUE(frames.ok()) << frames.status();
  EXPECT_EQ(frames->first, 0);
  EXPECT_EQ(frames->last, 3);
  frames = ReplayedFrames(rec, FrameRange{81, 90});
  EXPECT_TRUE(absl::IsInvalidArgument(frames.status()));
  EXPECT_EQ(frames.status().message(),
            "--frames 81-90 selects no frame of the recording (frames 0-80)");
}

}  // namespace
}  // namespace trajpred::client
