#include "model/ngsim/dataset_builder.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "absl/strings/str_cat.h"
#include "model/dataset/dataset_file.h"
#include "model/weights/sha256.h"
#include "tests/ngsim/synthetic_ngsim.h"

namespace trajpred {
namespace {

using ::testing::HasSubstr;

// Names carry the pid: the release and sanitizer runs of this test may overlap.
std::string TempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() / absl::StrCat(::getpid(), "_", name)).string();
}

std::string WriteTemp(const std::string& name, const std::string& bytes) {
  const std::string path = TempPath(name);
  std::ofstream(path, std::ios::binary) << bytes;
  return path;
}

// Lanes 1–4 of 20 vehicles 50 ft apart and one lane changer (2 → 3 at frame 300) among them.
std::vector<testing::SyntheticVehicle> Traffic() {
  std::vector<testing::SyntheticVehicle> vs = testing::Convoy(1, 1, 4, 0, 20, 50, 0, 599);
  vs.push_back(testing::Changer(500, 2, 3, 300, 120, 0, 599));
  return vs;
}

TEST(DatasetBuilderTest, BuildsFromSeveralFilesAndShapes) {
  testing::RenderOptions text;
  text.shape = testing::Shape::kText;
  const std::string plain = testing::Render(Traffic(), {});
  const std::string gz = testing::Gzip(testing::Render(Traffic(), text));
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
  EXPECT_EQ(build->report.sources[1].read.shape, NgsimShape::kWhitespaceText);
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

TEST(DatasetBuilderTest, ReadingErrorsNameTheFile) {
  const std::string path = WriteTemp("trajpred_builder_bad.csv", "Vehicle_ID,Frame_ID\n1,2\n");
  absl::StatusOr<DatasetBuild> build = BuildDataset({{path}}, {}, nullptr);
  ASSERT_FALSE(build.ok());
  EXPECT_THAT(build.status().message(), HasSubstr(path));
  std::filesystem::remove(path);
  EXPECT_FALSE(BuildDataset({{path}}, {}, nullptr).ok());  // missing file
}

TEST(DatasetBuilderTest, StrictModeStopsAtTheFirstProblem) {
  std::string text = testing::Render(Traffic(), {});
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
