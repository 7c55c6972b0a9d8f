// `trajpred dataset` end to end: flags, exit codes, the report's keys, the file it writes and
// what it records of its inputs.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>
#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "model/dataset/dataset_file.h"
#include "model/dataset/provenance.h"
#include "tests/tracks/synthetic_traffic.h"
#include "tests/train/trajpred_cli.h"

namespace trajpred {
namespace {

// This test's directory (testing::FreshTestDirectory).
std::filesystem::path kDir;

// Runs `trajpred dataset ARGS` in `cwd` (the test's working directory when empty).
int RunCli(const std::string& args, const std::filesystem::path& cwd = {}) {
  return testing::RunTrajpred(absl::StrCat("dataset ", args), kDir, cwd);
}

using testing::Slurp;

class DatasetCommandTest : public ::testing::Test {
 protected:
  void SetUp() override {
    kDir = testing::FreshTestDirectory();
    std::vector<testing::SyntheticVehicle> vs = testing::Convoy(1, 1, 4, 0, 20, 50, 0, 599);
    vs.push_back(testing::Changer(500, 2, 3, 300, 120, 0, 599));
    std::string text = testing::Render(vs, {});
    text += "777,1,2\n";  // a short line: vehicle 777 has no other row
    input_ = (kDir / "in.csv").string();
    std::ofstream(input_) << text;
  }
  void TearDown() override { std::filesystem::remove_all(kDir); }
  std::string input_;
};

TEST_F(DatasetCommandTest, WritesDatasetAndReport) {
  const std::string out = (kDir / "out.tpds").string(), report = (kDir / "r.json").string();
  ASSERT_EQ(RunCli(absl::StrCat("--ngsim ", input_, " --out ", out, " --report ", report,
                                " --frames 200-399 --split vehicle --seed 4")),
            0)
      << Slurp(kDir / "err");
  const nlohmann::json r = nlohmann::json::parse(Slurp(report));
  // Inputs outside the working directory are recorded by file name.
  EXPECT_EQ(r["selected_vehicles"]["in.csv"], nlohmann::json::array({500}));
  EXPECT_EQ(r["sources"][0]["path"], "in.csv");
  EXPECT_EQ(r["funnel"]["vehicles"], 81);
  EXPECT_EQ(r["funnel"]["divergence_over_10ft"], 1);
  EXPECT_EQ(r["pieces"], 200);
  EXPECT_EQ(r["train"].get<int>() + r["test"].get<int>(), 200);
  EXPECT_EQ(r["test"], 200);  // one ego: the vehicle split puts it whole on one side
  EXPECT_EQ(r["rejected_rows"], 1);
  EXPECT_EQ(r["neighbour_disagreement"]["any_slot_differs"], 0);
  EXPECT_EQ(r["sources"][0]["problem_counts"]["malformed_line"], 1);
  EXPECT_THAT(r["sources"][0]["problems"][0].get<std::string>(),
              ::testing::HasSubstr(absl::StrCat(input_, ":48602: line has 3 fields")));
  absl::StatusOr<Dataset> d = ReadDatasetFile(out);
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->size(), 200u);
  EXPECT_EQ(d->options.at("split"), "vehicle");
  EXPECT_EQ(d->options.at("frames"), "200-399");
  EXPECT_EQ(d->sources.at(0).path, "in.csv");
  EXPECT_EQ(r["sha256"], DatasetSha256(*d));
  EXPECT_THAT(Slurp(kDir / "err"), ::testing::HasSubstr("200 pieces"));
}

TEST_F(DatasetCommandTest, SameInputSameRecordWhateverItsSpelling) {
  std::filesystem::create_symlink(kDir, kDir / "via");
  std::vector<nlohmann::json> reports;
  std::vector<Dataset> datasets;
  // Relative, absolute, through a symlinked directory, and from a parent directory.
  for (const auto& [input, cwd] : std::vector<std::pair<std::string, std::filesystem::path>>{
           {"./in.csv", kDir},
           {input_, kDir},
           {(kDir / "via" / "in.csv").string(), kDir},
           {absl::StrCat("../", kDir.filename().string(), "/in.csv"), kDir}}) {
    const std::string n = absl::StrCat(reports.size());
    const std::string out = (kDir / ("o" + n)).string(), report = (kDir / ("r" + n)).string();
    ASSERT_EQ(RunCli(absl::StrCat("--ngsim=", input, " --out=", out, " --report=", report,
                                  " --frames=200-399"),
                     cwd),
              0)
        << input << "\n"
        << Slurp(kDir / "err");
    reports.push_back(nlohmann::json::parse(Slurp(report)));
    absl::StatusOr<Dataset> d = ReadDatasetFile(out);
    ASSERT_TRUE(d.ok()) << d.status();
    EXPECT_EQ(d->sources.at(0).path, "in.csv") << input;
    EXPECT_EQ(reports.back()["sources"][0]["path"], "in.csv") << input;
    datasets.push_back(*std::move(d));
  }
  for (size_t i = 1; i < reports.size(); ++i) {
    EXPECT_EQ(reports[i]["sha256"], reports[0]["sha256"]) << i;
    EXPECT_EQ(DatasetSha256(datasets[i]), DatasetSha256(datasets[0])) << i;
    EXPECT_EQ(reports[i]["sources"][0]["sha256"], reports[0]["sources"][0]["sha256"]) << i;
  }
  EXPECT_EQ(reports[0]["sha256"], DatasetSha256(datasets[0]));

  // From the parent directory the path is relative to it.
  ASSERT_EQ(RunCli(absl::StrCat("--ngsim=", kDir.filename().string(),
                                "/in.csv --out=", (kDir / "o").string(),
                                " --report=", (kDir / "r").string(), " --frames=200-399"),
                   kDir.parent_path()),
            0)
      << Slurp(kDir / "err");
  absl::StatusOr<Dataset> d = ReadDatasetFile((kDir / "o").string());
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->sources.at(0).path, (kDir.filename() / "in.csv").string());
  EXPECT_EQ(DatasetSha256(*d), DatasetSha256(datasets[0]));
}

// Every vehicle of four lanes as ego: the paper's eight neighbours keep the inner vehicles of
// lanes 2 and 3 alone; --min_neighbours=0 keeps every vehicle, its empty slots in the file's masks
// and the report counting the pieces by present neighbours.
TEST_F(DatasetCommandTest, MinNeighboursKeepsPiecesWithEmptySlots) {
  std::map<int, nlohmann::json> reports;
  std::map<int, Dataset> datasets;
  for (int k : {8, 5, 0}) {
    const std::string out = (kDir / absl::StrCat("o", k)).string();
    const std::string report = (kDir / absl::StrCat("r", k)).string();
    ASSERT_EQ(RunCli(absl::StrCat("--ngsim ", input_, " --out ", out, " --report ", report,
                                  " --egos all --stride 50 --frames=-399 --min_neighbours ", k)),
              0)
        << Slurp(kDir / "err");
    reports[k] = nlohmann::json::parse(Slurp(report));
    absl::StatusOr<Dataset> d = ReadDatasetFile(out);
    ASSERT_TRUE(d.ok()) << d.status();
    EXPECT_EQ(d->options.at("min_neighbours"), absl::StrCat(k));
    datasets[k] = *std::move(d);
  }
  for (int k : {8, 5, 0}) {
    const nlohmann::json& c = reports[k]["candidates"];
    int64_t sum = 0;
    for (int present = 0; present <= 8; ++present) {
      const int64_t n = c["kept_by_present_neighbours"][absl::StrCat(present)].get<int64_t>();
      if (present < k) {
        EXPECT_EQ(n, 0) << k << " " << present;
      }
      sum += n;
    }
    EXPECT_EQ(sum, c["kept"].get<int64_t>()) << k;
    EXPECT_EQ(reports[k]["pieces"], c["kept"]) << k;
    for (const PieceInfo& p : datasets[k].pieces) EXPECT_GE(PresentNeighbours(p.slots), k);
  }
  // The complete pieces are the same whatever the option.
  EXPECT_EQ(reports[0]["candidates"]["kept_by_present_neighbours"]["8"],
            reports[8]["candidates"]["kept"]);
  EXPECT_TRUE(SlotMasksOf(datasets[8]).empty());
  EXPECT_FALSE(SlotMasksOf(datasets[0]).empty());
  EXPECT_GT(datasets[0].size(), datasets[5].size());
  EXPECT_GT(datasets[5].size(), datasets[8].size());
  // With no minimum, no candidate is dropped for its neighbours.
  EXPECT_EQ(reports[0]["candidates"]["neighbour_missing"], 0);
  EXPECT_EQ(reports[0]["candidates"]["neighbour_history_short"], 0);
}

TEST_F(DatasetCommandTest, ZeroPiecesIsAnError) {
  const std::filesystem::path not_ngsim = kDir / "notes.csv";
  std::ofstream(not_ngsim) << "name,value\nalpha,1\nbeta,2\n";
  const std::filesystem::path out = kDir / "o", report = kDir / "r";
  EXPECT_EQ(RunCli(absl::StrCat("--ngsim ", not_ngsim.string(), " --out ", out.string(),
                                " --report ", report.string())),
            1);
  EXPECT_THAT(Slurp(kDir / "err"), ::testing::HasSubstr("0 pieces from " + not_ngsim.string()));
  EXPECT_FALSE(std::filesystem::exists(out));
  EXPECT_TRUE(std::filesystem::exists(report));  // the counts that say why
  // NGSIM input whose frame bounds exclude every piece.
  EXPECT_EQ(RunCli(absl::StrCat("--ngsim ", input_, " --out ", out.string(), " --report ",
                                report.string(), " --frames 100000-")),
            1);
  EXPECT_THAT(Slurp(kDir / "err"), ::testing::HasSubstr("0 pieces from " + input_));
  EXPECT_FALSE(std::filesystem::exists(out));
}

// An NGSIM file given as SUMO FCD fails naming the file and line; neighbours from NGSIM's columns
// are refused for SUMO input, which has none.
TEST_F(DatasetCommandTest, SumoInputIsCheckedAsSuch) {
  const std::string io =
      absl::StrCat(" --out ", (kDir / "o").string(), " --report ", (kDir / "r").string());
  EXPECT_EQ(RunCli(absl::StrCat("--sumo_fcd ", input_, io)), 1);
  EXPECT_THAT(Slurp(kDir / "err"),
              ::testing::HasSubstr(input_ + ":1: not a SUMO FCD file: XML error"));
  const std::filesystem::path fcd = kDir / "fcd.xml";
  std::ofstream(fcd) << "<fcd-export>\n<timestep time=\"0.00\"/>\n</fcd-export>\n";
  EXPECT_EQ(RunCli(absl::StrCat("--sumo_fcd ", fcd.string(), io, " --neighbours columns")), 1);
  EXPECT_THAT(Slurp(kDir / "err"), ::testing::HasSubstr("which SUMO FCD input has not"));
  EXPECT_EQ(RunCli(absl::StrCat("--sumo_fcd ", fcd.string(), io)), 1);
  EXPECT_THAT(Slurp(kDir / "err"), ::testing::HasSubstr("0 pieces from " + fcd.string()));
}

TEST_F(DatasetCommandTest, StrictModeFailsWithTheLine) {
  EXPECT_EQ(RunCli(absl::StrCat("--ngsim ", input_, " --out ", (kDir / "o").string(), " --report ",
                                (kDir / "r").string(), " --strict")),
            1);
  EXPECT_THAT(Slurp(kDir / "err"), ::testing::HasSubstr(":48602: line has 3 fields"));
  EXPECT_FALSE(std::filesystem::exists(kDir / "o"));
}

TEST_F(DatasetCommandTest, BadFlagsAreUsageErrors) {
  const std::string io =
      absl::StrCat(" --out ", (kDir / "o").string(), " --report ", (kDir / "r").string());
  std::vector<std::string> bad = {"--out x --report y",
                                  absl::StrCat("--ngsim ", input_, " --report y"),
                                  absl::StrCat("--sumo_fcd=", io)};
  const std::string ngsim = absl::StrCat("--ngsim ", input_, io);
  for (const char* flag :
       {" --lanes 0-3", " --frames 9-1", " --egos some", " --split halves", " --neighbours nearest",
        " --stride 0", " --min_neighbours 9", " --min_neighbours -1", " --seed -1",
        " --stride 2147483648", " --test_fraction nan", " --test_fraction 1.5", " --epochs 3",
        " --bogus 1"}) {
    bad.push_back(ngsim + flag);
  }
  bad.push_back(absl::StrCat(ngsim, " ", input_));
  const std::string sumo = absl::StrCat("--sumo_fcd ", input_, io);
  for (const char* flag : {" --sumo_lane_width 0", " --sumo_median_y inf"}) {
    bad.push_back(sumo + flag);
  }
  for (const std::string& flags : bad) {
    EXPECT_EQ(RunCli(flags), 2) << flags;
  }
  EXPECT_EQ(RunCli("--out x --report y"), 2);
  EXPECT_THAT(Slurp(kDir / "err"),
              ::testing::HasSubstr("--ngsim or --sumo_fcd needs at least one file"));
  EXPECT_EQ(RunCli(absl::StrCat("--ngsim ", (kDir / "missing.csv").string(), io)), 1);
  EXPECT_THAT(Slurp(kDir / "err"), ::testing::HasSubstr("missing.csv"));
}

}  // namespace
}  // namespace trajpred
