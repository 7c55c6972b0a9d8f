// `trajpred dataset-stats` end to end: the JSON and Markdown of each file and each side of its
// split (the figures those of model/dataset/piece_statistics.h), and its errors.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "model/dataset/dataset_file.h"
#include "model/dataset/piece_statistics.h"
#include "model/dataset/provenance.h"
#include "model/training/synthetic_dataset.h"
#include "tests/train/trajpred_cli.h"
#include "util/file_io.h"

namespace trajpred {
namespace {

using ::testing::HasSubstr;
using testing::Slurp;

class DatasetStatsCommandTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::FreshTestDirectory();
    d_ = SyntheticDataset(50, 4, 0.4, 7);
    d_.sources = {{"d.csv", std::string(64, 'd')}};
    ASSERT_TRUE(WriteDatasetFile(Path("d.tpds"), d_).ok());
  }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  int Run(const std::string& args) { return testing::RunTrajpred("dataset-stats " + args, dir_); }

  std::filesystem::path dir_;
  Dataset d_;
};

void ExpectDistribution(const nlohmann::json& got, const std::optional<Distribution>& want) {
  ASSERT_TRUE(want.has_value());
  EXPECT_DOUBLE_EQ(got["mean"].get<double>(), want->mean);
  EXPECT_DOUBLE_EQ(got["min"].get<double>(), want->min);
  EXPECT_DOUBLE_EQ(got["p10"].get<double>(), want->p10);
  EXPECT_DOUBLE_EQ(got["p50"].get<double>(), want->p50);
  EXPECT_DOUBLE_EQ(got["p90"].get<double>(), want->p90);
  EXPECT_DOUBLE_EQ(got["max"].get<double>(), want->max);
}

TEST_F(DatasetStatsCommandTest, DescribesEverySideOfTheSplit) {
  ASSERT_EQ(Run(absl::StrCat("--datasets=", Path("d.tpds"), " --json=", Path("s.json"))), 0)
      << Slurp(dir_ / "err");
  const nlohmann::json json = nlohmann::json::parse(Slurp(dir_ / "s.json"));
  EXPECT_EQ(json["speed_edges_m_s"], nlohmann::json::array({8, 22}));
  ASSERT_EQ(json["datasets"].size(), 1u);
  const nlohmann::json& file = json["datasets"][0];
  EXPECT_EQ(file["path"], Path("d.tpds"));
  EXPECT_EQ(file["pieces_sha256"], DatasetSha256(d_));
  EXPECT_EQ(file["sources"][0]["path"], "d.csv");
  EXPECT_EQ(file["options"]["synthetic_seed"], "4");

  const std::vector<SpeedBand> bands = SpeedBandsBetween({8, 22});
  const std::string md = Slurp(dir_ / "out");
  EXPECT_THAT(md, HasSubstr("| dataset | subset | pieces | egos | mean | min | p10 | median | p90 "
                            "| max | < 8 m/s | 8-22 m/s | >= 22 m/s | lateral p50 / p90 (ft) |"));
  for (const auto& [name, split] : std::vector<std::pair<std::string, std::optional<Split>>>{
           {"all", std::nullopt}, {"train", Split::kTrain}, {"test", Split::kTest}}) {
    SCOPED_TRACE(name);
    const PieceStatistics want = ComputePieceStatistics(d_, split, bands);
    const nlohmann::json& got = file["subsets"][name];
    EXPECT_EQ(got["pieces"], want.pieces);
    EXPECT_EQ(got["egos"], want.egos);
    ExpectDistribution(got["speed_m_s"], want.speed_ms);
    ExpectDistribution(got["lateral_motion_ft"], want.lateral_motion_ft);
    ASSERT_EQ(got["speed_bands"].size(), 3u);
    int64_t counted = 0;
    for (size_t b = 0; b < 3; ++b) {
      EXPECT_EQ(got["speed_bands"][b]["band"], SpeedBandName(bands[b]));
      EXPECT_EQ(got["speed_bands"][b]["pieces"], want.speed_bands[b].pieces);
      counted += want.speed_bands[b].pieces;
    }
    EXPECT_EQ(counted, want.pieces);
    const Distribution& v = *want.speed_ms;
    EXPECT_THAT(
        md, HasSubstr(absl::StrFormat(
                "| %s | %s | %d | %d | %.1f | %.1f | %.1f | %.1f | %.1f | %.1f | ", Path("d.tpds"),
                name, want.pieces, want.egos, v.mean, v.min, v.p10, v.p50, v.p90, v.max)));
  }
  // 50 pieces, the last 40 % on the test side; egos cycle over 7 vehicles.
  EXPECT_EQ(file["subsets"]["all"]["pieces"], 50);
  EXPECT_EQ(file["subsets"]["test"]["pieces"], 20);
  EXPECT_EQ(file["subsets"]["all"]["egos"], 7);
}

TEST_F(DatasetStatsCommandTest, FilesInOrderAnEmptySideAndTheJsonOnStdout) {
  Dataset train_only = SyntheticDataset(12, 5, 0.0, 3);
  ASSERT_TRUE(WriteDatasetFile(Path("t.tpds"), train_only).ok());
  ASSERT_EQ(Run(absl::StrCat("--datasets=", Path("d.tpds"), ",", Path("t.tpds"))), 0)
      << Slurp(dir_ / "err");
  const std::string out = Slurp(dir_ / "out");
  EXPECT_LT(out.find(absl::StrCat("| ", Path("d.tpds"), " | all |")),
            out.find(absl::StrCat("| ", Path("t.tpds"), " | all |")));
  EXPECT_THAT(out,
              HasSubstr(absl::StrCat("| ", Path("t.tpds"),
                                     " | test | 0 | 0 | – | – | – | – | – | – | – | – | – | – |")));
  const size_t start = out.find("```json\n");
  ASSERT_NE(start, std::string::npos) << out;
  const nlohmann::json json = nlohmann::json::parse(
      out.substr(start + 8, out.rfind("```") - start - 8), nullptr, /*allow_exceptions=*/false);
  ASSERT_FALSE(json.is_discarded()) << out;
  ASSERT_EQ(json["datasets"].size(), 2u);
  const nlohmann::json& test = json["datasets"][1]["subsets"]["test"];
  EXPECT_EQ(test["pieces"], 0);
  EXPECT_TRUE(test["speed_m_s"].is_null());
  EXPECT_TRUE(test["lateral_motion_ft"].is_null());
  EXPECT_TRUE(test["speed_bands"][0]["share"].is_null());
  EXPECT_EQ(json["datasets"][1]["subsets"]["train"]["pieces"], 12);
}

// Pieces with empty slots are counted by their number of present neighbours, per side.
TEST_F(DatasetStatsCommandTest, CountsPiecesByPresentNeighbours) {
  Dataset masked = SyntheticDataset(30, 6, 0.5, 5);
  for (size_t i = 0; i < masked.size(); ++i) {
    // Piece i lacks its first i % 9 neighbour slots (the ego's is skipped).
    int removed = 0;
    for (int s = 0; s < kSlots && removed < static_cast<int>(i % 9); ++s) {
      if (s == kEgoSlot) continue;
      masked.pieces[i].slots &= static_cast<SlotMask>(~SlotBit(s));
      ++removed;
    }
  }
  ASSERT_TRUE(WriteDatasetFile(Path("m.tpds"), masked).ok());
  ASSERT_EQ(Run(absl::StrCat("--datasets=", Path("m.tpds"), " --json=", Path("m.json"))), 0)
      << Slurp(dir_ / "err");
  const nlohmann::json json = nlohmann::json::parse(Slurp(dir_ / "m.json"));
  const nlohmann::json& subsets = json["datasets"][0]["subsets"];
  for (const auto& [name, split] : std::vector<std::pair<std::string, std::optional<Split>>>{
           {"all", std::nullopt}, {"train", Split::kTrain}, {"test", Split::kTest}}) {
    std::array<int64_t, kSlots> want = {};
    for (const PieceInfo& p : masked.pieces) {
      if (!split || p.split == *split) ++want[PresentNeighbours(p.slots)];
    }
    EXPECT_EQ(ComputePieceStatistics(masked, split, {}).by_present_neighbours, want) << name;
    for (int k = 0; k < kSlots; ++k) {
      EXPECT_EQ(subsets[name]["by_present_neighbours"][absl::StrCat(k)], want[k]) << name << k;
    }
  }
  // 30 pieces cycle over 8, 7, …, 0 present neighbours: 4 of 8 to 6, 3 of 5 to 0.
  EXPECT_EQ(subsets["all"]["by_present_neighbours"]["8"], 4);
  EXPECT_EQ(subsets["all"]["by_present_neighbours"]["0"], 3);
  EXPECT_THAT(Slurp(dir_ / "out"), HasSubstr(absl::StrCat("| ", Path("m.tpds"),
                                                          " | all | 3 | 3 | 3 | 3 | 3 | 3 | 4 | "
                                                          "4 | 4 |")));
}

TEST_F(DatasetStatsCommandTest, ErrorsNameTheirCause) {
  EXPECT_EQ(Run(""), 2);
  EXPECT_THAT(Slurp(dir_ / "err"), HasSubstr("--datasets"));
  EXPECT_EQ(Run(Path("d.tpds")), 2);
  EXPECT_THAT(Slurp(dir_ / "err"), HasSubstr("unexpected argument"));
  EXPECT_EQ(Run(absl::StrCat("--datasets=", Path("d.tpds"), " --speed=1-2")), 2);
  EXPECT_THAT(Slurp(dir_ / "err"), HasSubstr("--speed"));
  EXPECT_EQ(Run(absl::StrCat("--datasets=", Path("d.tpds"), ",", Path("none.tpds"))), 1);
  EXPECT_THAT(Slurp(dir_ / "err"), HasSubstr("none.tpds"));
  // A file whose version this build does not read.
  std::string bytes = *ReadFileBytes(Path("d.tpds"));
  bytes[8] = 9;
  ASSERT_TRUE(WriteFileAtomically(Path("v9.tpds"), bytes).ok());
  EXPECT_EQ(Run(absl::StrCat("--datasets=", Path("v9.tpds"))), 1);
  EXPECT_THAT(Slurp(dir_ / "err"), HasSubstr("v9.tpds: dataset file: version 9"));
}

}  // namespace
}  // namespace trajpred
