// `trajpred dataset` end to end: flags, exit codes, the report's keys, the file it writes.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "model/dataset/dataset_file.h"
#include "tests/ngsim/synthetic_ngsim.h"

namespace trajpred {
namespace {

// One directory per test and process: ctest runs tests of this file in parallel.
std::filesystem::path kDir;

int RunCli(const std::string& args) {
  const std::string command =
      absl::StrCat(TRAJPRED_CLI, " dataset ", args, " >", (kDir / "stdout").string(), " 2>",
                   (kDir / "stderr").string());
  const int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string Slurp(const std::filesystem::path& p) {
  std::ifstream in(p);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

class DatasetCommandTest : public ::testing::Test {
 protected:
  void SetUp() override {
    kDir = std::filesystem::temp_directory_path() /
           absl::StrCat("trajpred_cli_test_",
                        ::testing::UnitTest::GetInstance()->current_test_info()->name(), "_",
                        ::getpid());
    std::filesystem::create_directories(kDir);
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
      << Slurp(kDir / "stderr");
  const nlohmann::json r = nlohmann::json::parse(Slurp(report));
  EXPECT_EQ(r["selected_vehicles"][input_], nlohmann::json::array({500}));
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
  EXPECT_THAT(Slurp(kDir / "stderr"), ::testing::HasSubstr("200 pieces"));
}

TEST_F(DatasetCommandTest, StrictModeFailsWithTheLine) {
  EXPECT_EQ(RunCli(absl::StrCat("--ngsim ", input_, " --out ", (kDir / "o").string(), " --report ",
                                (kDir / "r").string(), " --strict")),
            1);
  EXPECT_THAT(Slurp(kDir / "stderr"), ::testing::HasSubstr(":48602: line has 3 fields"));
  EXPECT_FALSE(std::filesystem::exists(kDir / "o"));
}

TEST_F(DatasetCommandTest, BadFlagsAreUsageErrors) {
  const std::string io =
      absl::StrCat(" --out ", (kDir / "o").string(), " --report ", (kDir / "r").string());
  for (const std::string& flags :
       {std::string("--out x --report y"), absl::StrCat("--ngsim ", input_, " --report y"),
        absl::StrCat("--ngsim ", input_, io, " --lanes 0-3"),
        absl::StrCat("--ngsim ", input_, io, " --frames 9-1"),
        absl::StrCat("--ngsim ", input_, io, " --egos some"),
        absl::StrCat("--ngsim ", input_, io, " --split halves"),
        absl::StrCat("--ngsim ", input_, io, " --neighbours nearest"),
        absl::StrCat("--ngsim ", input_, io, " --stride 0"),
        absl::StrCat("--ngsim ", input_, io, " --seed -1"),
        absl::StrCat("--ngsim ", input_, io, " --bogus 1")}) {
    EXPECT_EQ(RunCli(flags), 2) << flags;
  }
  EXPECT_EQ(RunCli(absl::StrCat("--ngsim ", (kDir / "missing.csv").string(), io)), 1);
  EXPECT_THAT(Slurp(kDir / "stderr"), ::testing::HasSubstr("missing.csv"));
}

}  // namespace
}  // namespace trajpred
