#include "model/dataset/dataset_builder.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "absl/strings/str_cat.h"
#include "model/dataset/dataset_file.h"
#include "model/weights/sha256.h"
#include "tests/tracks/synthetic_traffic.h"
#include "tests/util/gzip_testing.h"

namespace trajpred {
namespace {

using ::testing::HasSubstr;
using testing::LaneChangeTraffic;
using testing::RenderFcd;
using testing::SyntheticSumoLanes;
using testing::TempPath;
using testing::WriteTemp;

TEST(DatasetBuilderTest, BuildsFromSeveralFilesAndShapes) {
  testing::RenderOptions text;
  text.shape = testing::Shape::kText;
  const std::string plain = testing::Render(LaneChangeTraffic(), {});
  const std::string gz = testing::Gzip(testing::Render(LaneChangeTraffic(), text));
  const std::vector<std::string> paths = {WriteTemp("trajpred_builder_a.csv", plain),
                                          WriteTemp("trajpred_builder_b.txt.gz", gz)};
  const std::vector<TrackInput> inputs = {{paths[0]}, {paths[1]}};
  DatasetBuildOptions o;
  o.pieces.last_frame = 400;
  o.seed = 9;
  std::vector<std::string> progress;
  absl::StatusOr<DatasetBuild> build =
      BuildDataset(inputs, o, [&](absl::string_view m) { progress.emplace_back(m); });
  ASSERT_TRUE(build.ok()) << build.status();
  const Dataset& d = build->dataset;
  // t = 170 … 400 for each of the two files.
  ASSERT_EQ(d.size(), 2u * 231);
  ASSERT_EQ(d.sources.size(), 2u);
  EXPECT_EQ(d.sources[0].sha256, Sha256Hex(plain));
  EXPECT_EQ(d.sources[1].sha256, Sha256Hex(gz));
  EXPECT_EQ(d.pieces.front().source, 0u);
  EXPECT_EQ(d.pieces.back().source, 1u);
  // Both shapes give the same tensors.
  for (size_t k = 0; k < kSceneFloats; ++k) EXPECT_EQ(d.scene(5)[k], d.scene(231 + 5)[k]);
  EXPECT_EQ(build->report.train + build->report.test, 462);
  EXPECT_EQ(build->report.test, 139);  // round(0.3 × 462)
  EXPECT_EQ(build->report.funnel.passed[0], 2 * 81);
  EXPECT_EQ(build->report.funnel.passed[5], 2);
  ASSERT_EQ(build->report.sources.size(), 2u);
  EXPECT_EQ(build->report.sources[1].read.shape, TrackFileShape::kNgsimText);
  ASSERT_EQ(build->report.sources[0].egos.size(), 1u);
  EXPECT_EQ(build->report.sources[0].egos[0].vehicle_id, 500);
  EXPECT_EQ(build->report.sources[0].egos[0].pieces, 231);
  EXPECT_EQ(d.options.at("lanes"), "1-4");
  EXPECT_EQ(d.options.at("frames"), "-400");
  EXPECT_EQ(d.options.at("seed"), "9");
  EXPECT_EQ(d.options.at("split"), "random");
  EXPECT_FALSE(progress.empty());

  // Through the file and back.
  const std::string out = TempPath("trajpred_builder.tpds");
  ASSERT_TRUE(WriteDatasetFile(out, d).ok());
  absl::StatusOr<Dataset> back = ReadDatasetFile(out);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->scenes, d.scenes);
  EXPECT_EQ(back->options, d.options);
  for (const std::string& p : paths) std::filesystem::remove(p);
  std::filesystem::remove(out);
}

TEST(DatasetBuilderTest, SumoFcdBuildsTheSameDatasetAsNgsimAndGzipChangesNothingButTheDigest) {
  const std::string csv = WriteTemp("fcd_builder.csv", testing::Render(LaneChangeTraffic(), {}));
  const std::string xml_text = RenderFcd(LaneChangeTraffic(), 0);
  const std::string gz_text = testing::Gzip(xml_text.substr(0, 9000)) +
                              testing::Gzip(xml_text.substr(9000));  // two gzip members
  const std::string xml = WriteTemp("fcd_builder.xml", xml_text);
  const std::string gz = WriteTemp("fcd_builder.xml.gz", gz_text);
  DatasetBuildOptions o;
  o.pieces.last_frame = 400;
  o.read.sumo = SyntheticSumoLanes();
  absl::StatusOr<DatasetBuild> from_ngsim = BuildDataset({{csv}}, o, nullptr);
  absl::StatusOr<DatasetBuild> from_sumo =
      BuildDataset({{xml, TrackFormat::kSumoFcd}, {gz, TrackFormat::kSumoFcd}}, o, nullptr);
  ASSERT_TRUE(from_ngsim.ok()) << from_ngsim.status();
  ASSERT_TRUE(from_sumo.ok()) << from_sumo.status();
  const Dataset& a = from_ngsim->dataset;
  const Dataset& b = from_sumo->dataset;
  ASSERT_EQ(a.size(), 231u);  // t = 170 … 400 around the one lane change
  ASSERT_EQ(b.size(), 2 * a.size());
  for (size_t i = 0; i < a.size(); ++i) {
    for (size_t half = 0; half < 2; ++half) {
      const size_t j = half * a.size() + i;
      ASSERT_EQ(b.pieces[j].frame, a.pieces[i].frame);
      for (size_t k = 0; k < kSceneFloats; ++k) ASSERT_NEAR(b.scene(j)[k], a.scene(i)[k], 1e-4);
      for (size_t k = 0; k < kFutureFloats; ++k) ASSERT_NEAR(b.future(j)[k], a.future(i)[k], 1e-4);
    }
  }
  EXPECT_EQ(b.sources[0].sha256, Sha256Hex(xml_text));
  EXPECT_EQ(b.sources[1].sha256, Sha256Hex(gz_text));
  EXPECT_EQ(from_sumo->report.sources[1].read.shape, TrackFileShape::kSumoFcd);
  // 12 ft in metres is 3.6576000000000004: recorded as "3.6576", a rebuild would take another
  // lane width.
  EXPECT_EQ(b.options.at("sumo_lane_width_m"), "3.6576000000000004");
  EXPECT_EQ(std::stod(b.options.at("sumo_lane_width_m")), SyntheticSumoLanes().lane_width_m);
  EXPECT_EQ(b.options.at("source_formats"), "sumo_fcd,sumo_fcd");
  EXPECT_EQ(a.options.count("sumo_lane_width_m"), 0u);
  EXPECT_EQ(a.options.count("source_formats"), 0u);  // NGSIM-only records stay as they were
  absl::StatusOr<DatasetBuild> mixed =
      BuildDataset({{csv}, {xml, TrackFormat::kSumoFcd}}, o, nullptr);
  ASSERT_TRUE(mixed.ok()) << mixed.status();
  EXPECT_EQ(mixed->dataset.options.at("source_formats"), "ngsim,sumo_fcd");

  o.pieces.neighbours = NeighbourMode::kColumns;
  absl::StatusOr<DatasetBuild> columns = BuildDataset({{xml, TrackFormat::kSumoFcd}}, o, nullptr);
  ASSERT_FALSE(columns.ok());
  EXPECT_THAT(columns.status().message(), HasSubstr("Preceding/Following"));
  for (const std::string& p : {csv, xml, gz}) std::filesystem::remove(p);
}

// A vehicle's problem drops its track, counted by kind; the others are kept.
TEST(DatasetBuilderTest, ReadingErrorsNameTheFile) {
  const std::string path = WriteTemp("trajpred_builder_bad.csv", "Vehicle_ID,Frame_ID\n1,2\n");
  absl::StatusOr<DatasetBuild> build = BuildDataset({{path}}, {}, nullptr);
  ASSERT_FALSE(build.ok());
  EXPECT_THAT(build.status().message(), HasSubstr(path));
  std::filesystem::remove(path);
  EXPECT_FALSE(BuildDataset({{path}}, {}, nullptr).ok());  // missing file
}

TEST(DatasetBuilderTest, StrictModeStopsAtTheFirstProblem) {
  std::string text = testing::Render(LaneChangeTraffic(), {});
  text += "5,9999,600\n";
  const std::string path = WriteTemp("trajpred_builder_strict.csv", text);
  DatasetBuildOptions o;
  ASSERT_TRUE(BuildDataset({{path}}, o, nullptr).ok());
  EXPECT_EQ(BuildDataset({{path}}, o, nullptr)->report.sources[0].read.rows_rejected, 601);
  o.read.ngsim.strict = true;
  absl::StatusOr<DatasetBuild> strict = BuildDataset({{path}}, o, nullptr);
  ASSERT_FALSE(strict.ok());
  EXPECT_THAT(strict.status().message(), HasSubstr("line has 3 fields"));
  std::filesystem::remove(path);
}

TEST(IntSetTest, ParsesAndFormatsLaneSets) {
  EXPECT_EQ(*ParseIntSet("1-4"), (std::set<int32_t>{1, 2, 3, 4}));
  EXPECT_EQ(*ParseIntSet("1-3,5"), (std::set<int32_t>{1, 2, 3, 5}));
  EXPECT_EQ(*ParseIntSet("7"), (std::set<int32_t>{7}));
  for (const char* bad : {"", "0-3", "4-1", "a", "1-", "1,,2", "-3"}) {
    EXPECT_FALSE(ParseIntSet(bad).ok()) << bad;
  }
  EXPECT_EQ(FormatIntSet({1, 2, 3, 5, 7, 8}), "1-3,5,7-8");
}

}  // namespace
}  // namespace trajpred
