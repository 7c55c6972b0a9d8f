#include "client/replay_predictions.h"

#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/server/test_models.h"
#include "util/file_io.h"

namespace trajpred::client {
namespace {

namespace v1 = trajpred::v1;
using ::testing::HasSubstr;

// Frame 12: vehicle 7 by the model and 9 by the fallback, with values that print long; a frame
// error, which has no row.
std::vector<v1::FrameResult> Results() {
  std::vector<v1::FrameResult> results(2);
  v1::FrameResult& r = results[0];
  r.set_frame_id(12);
  r.set_time_us(1'200'000);
  for (int32_t vehicle : {7, 9}) {
    v1::VehiclePrediction* p = r.add_predictions();
    p->set_vehicle_id(vehicle);
    p->mutable_model()->set_name(vehicle == 7 ? "cnn, \"quoted\"" : "cv");
    p->mutable_model()->set_version("ab12");
    p->set_fallback(vehicle == 9);
    for (int k = 0; k < 10; ++k) {
      v1::Point* point = p->mutable_future()->add_points();
      point->set_x(0.1 + 0.2 * k);
      point->set_y(k == 3 ? std::numeric_limits<double>::denorm_min() : -1e300 / (k + 1));
    }
    for (int s = 0; s < 9; ++s) p->add_neighbour_ids(s == 4 ? vehicle : (s % 2 ? -1 : 100 + s));
    p->set_slot_mask(vehicle == 9 ? 0x010 : 0x155);  // the ego alone; the even slots
  }
  results[1].set_frame_id(13);
  results[1].mutable_error()->set_message("frame 13: bad");
  return results;
}

class PredictionsFileTest : public ::testing::TestWithParam<PredictionsFormat> {
 protected:
  void SetUp() override { dir_ = testing::MakeTempDir("replay_predictions"); }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string dir_;
};

// Every row reads back to the same values, to the bit.
TEST_P(PredictionsFileTest, EveryPredictionReadsBackExactly) {
  const std::string path = dir_ + "/p";
  absl::StatusOr<std::unique_ptr<PredictionsWriter>> writer =
      PredictionsWriter::Open(path, GetParam());
  ASSERT_TRUE(writer.ok()) << writer.status();
  const std::vector<v1::FrameResult> results = Results();
  for (const v1::FrameResult& r : results) ASSERT_TRUE((*writer)->Add(r).ok());
  EXPECT_EQ((*writer)->rows(), 2);
  ASSERT_TRUE((*writer)->Close().ok());

  const absl::StatusOr<std::vector<PredictionRow>> rows = ReadPredictions(path);
  ASSERT_TRUE(rows.ok()) << rows.status();
  ASSERT_EQ(rows->size(), 2u);
  for (int i = 0; i < 2; ++i) {
    const PredictionRow& row = (*rows)[i];
    const v1::VehiclePrediction& p = results[0].predictions(i);
    EXPECT_EQ(row.frame, 12);
    EXPECT_EQ(row.time_us, 1'200'000);
    EXPECT_EQ(row.vehicle, p.vehicle_id());
    EXPECT_EQ(row.model, p.model().name());
    EXPECT_EQ(row.version, "ab12");
    EXPECT_EQ(row.fallback, p.fallback());
    for (int k = 0; k < 10; ++k) {
      EXPECT_EQ(row.future[2 * k], p.future().points(k).x()) << k;
      EXPECT_EQ(row.future[2 * k + 1], p.future().points(k).y()) << k;
    }
    for (int s = 0; s < 9; ++s) EXPECT_EQ(row.neighbours[s], p.neighbour_ids(s)) << s;
    EXPECT_EQ(row.slot_mask, p.slot_mask());
  }
}

TEST_P(PredictionsFileTest, APredictionWithoutTenPointsIsRefusedNamingIt) {
  absl::StatusOr<std::unique_ptr<PredictionsWriter>> writer =
      PredictionsWriter::Open(dir_ + "/p", GetParam());
  ASSERT_TRUE(writer.ok()) << writer.status();
  v1::FrameResult r = Results()[0];
  r.mutable_predictions(1)->mutable_future()->mutable_points()->RemoveLast();
  const absl::Status s = (*writer)->Add(r);
  EXPECT_TRUE(absl::IsDataLoss(s)) << s;
  EXPECT_EQ(s.message(),
            "frame 12: vehicle 9: the server sent 9 future points and 9 neighbour ids, expected 10 "
            "and 9");
}

INSTANTIATE_TEST_SUITE_P(BothFormats, PredictionsFileTest,
                         ::testing::Values(PredictionsFormat::kCsv, PredictionsFormat::kJsonLines));

TEST(PredictionsFileFormatTest, TheFormatIsGivenOrFollowsTheExtension) {
  EXPECT_EQ(*ChoosePredictionsFormat("p.csv", ""), PredictionsFormat::kCsv);
  EXPECT_EQ(*ChoosePredictionsFormat("P.CSV", ""), PredictionsFormat::kCsv);
  EXPECT_EQ(*ChoosePredictionsFormat("p.jsonl", ""), PredictionsFormat::kJsonLines);
  EXPECT_EQ(*ChoosePredictionsFormat("p.csv", "jsonl"), PredictionsFormat::kJsonLines);
  EXPECT_EQ(*ChoosePredictionsFormat("p.out", "csv"), PredictionsFormat::kCsv);
  EXPECT_THAT(ChoosePredictionsFormat("p.txt", "").status().message(),
              HasSubstr("--out 'p.txt': the format follows the extension (.csv or .jsonl)"));
  EXPECT_EQ(ChoosePredictionsFormat("p.csv", "parquet").status().message(),
            "--out_format 'parquet' is not csv or jsonl");
}

TEST(PredictionsFileFormatTest, TheCsvHasAHeaderAndQuotesWhatNeedsIt) {
  const std::string dir = testing::MakeTempDir("replay_predictions_csv");
  const std::string path = dir + "/p.csv";
  absl::StatusOr<std::unique_ptr<PredictionsWriter>> writer =
      PredictionsWriter::Open(path, PredictionsFormat::kCsv);
  ASSERT_TRUE(writer.ok()) << writer.status();
  ASSERT_TRUE((*writer)->Add(Results()[0]).ok());
  ASSERT_TRUE((*writer)->Close().ok());
  const absl::StatusOr<std::string> text = ReadFileBytes(path);
  ASSERT_TRUE(text.ok()) << text.status();
  EXPECT_THAT(*text, ::testing::StartsWith("frame,time_us,vehicle,model,version,fallback,x1,y1,"));
  EXPECT_THAT(
      *text,
      HasSubstr(",neighbour7,neighbour8,slot_mask\n12,1200000,7,\"cnn, \"\"quoted\"\"\",ab12,"
                "false,0.1,-1e+300,"));
  std::filesystem::remove_all(dir);
}

// A write that fails shows at the latest when the file is closed.
TEST(PredictionsFileFormatTest, AFailedWriteIsReportedNamingTheFlag) {
  EXPECT_THAT(
      PredictionsWriter::Open("/nonexistent/dir/p.csv", PredictionsFormat::kCsv).status().message(),
      HasSubstr("--out: cannot open '/nonexistent/dir/p.csv' for writing: No such file"));
  if (!std::filesystem::exists("/dev/full")) GTEST_SKIP() << "no /dev/full";
  absl::StatusOr<std::unique_ptr<PredictionsWriter>> writer =
      PredictionsWriter::Open("/dev/full", PredictionsFormat::kCsv);
  ASSERT_TRUE(writer.ok()) << writer.status();
  absl::Status s = (*writer)->Add(Results()[0]);
  if (s.ok()) s = (*writer)->Close();
  EXPECT_TRUE(absl::IsDataLoss(s)) << s;
  EXPECT_THAT(s.message(), HasSubstr("--out: writing '/dev/full' failed: No space left on device"));
}

}  // namespace
}  // namespace trajpred::client
