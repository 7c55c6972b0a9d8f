// End to end through the `trajpred` binary: train → evaluate → plot on a small synthetic
// dataset file, and the errors a user gets for bad flags.
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"
#include "model/dataset/dataset_file.h"
#include "model/training/synthetic_dataset.h"
#include "model/weights/model_file.h"

namespace trajpred {
namespace {

std::string Slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

class CliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    // One directory per test: ctest runs the tests of this file in parallel processes.
    dir_ = (std::filesystem::path(::testing::TempDir()) /
            absl::StrCat("trajpred_cli_", getpid(), "_",
                         ::testing::UnitTest::GetInstance()->current_test_info()->name()))
               .string();
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
    ASSERT_TRUE(WriteDatasetFile(dir_ + "/d.tpds", SyntheticDataset(120, 3, 0.3, 6)).ok());
  }
  // Runs `trajpred ARGS`, returns the exit code; stdout and stderr go to dir_/out, dir_/err.
  int Run(const std::string& args) {
    const std::string cmd =
        absl::StrCat(TRAJPRED_BINARY, " ", args, " > ", dir_, "/out 2> ", dir_, "/err");
    const int status = std::system(cmd.c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  std::string dir_;
};

TEST_F(CliTest, TrainEvaluatePlot) {
  ASSERT_EQ(Run(absl::StrCat("train --dataset ", dir_, "/d.tpds --arch cnn_lstm --epochs 2 --out ",
                             dir_, "/m.safetensors --csv ", dir_, "/log.csv --checkpoint ", dir_,
                             "/m.ckpt --validate")),
            0)
      << Slurp(dir_ + "/err");
  const std::string csv = Slurp(dir_ + "/log.csv");
  EXPECT_EQ(csv.rfind("epoch,train_loss,seconds,test_rmse_1s_m", 0), 0u) << csv;
  EXPECT_NE(csv.find("\n2,"), std::string::npos) << csv;
  absl::StatusOr<LoadedModel> model = LoadModelFile(dir_ + "/m.safetensors");
  ASSERT_TRUE(model.ok()) << model.status();
  EXPECT_EQ(model->architecture, Architecture::kCnnLstm);
  for (const char* key :
       {"dataset_sha256", "split", "epochs", "seed", "test_rmse_m_1s_to_5s", "dataset_sources"}) {
    EXPECT_TRUE(model->metadata.count(key)) << key;
  }
  EXPECT_EQ(model->metadata["epochs"], "2");

  // A rerun with the finished checkpoint trains nothing more and writes the same weights.
  ASSERT_EQ(Run(absl::StrCat("train --dataset ", dir_, "/d.tpds --arch cnn_lstm --epochs 2 --out ",
                             dir_, "/m2.safetensors --checkpoint ", dir_, "/m.ckpt --quiet")),
            0)
      << Slurp(dir_ + "/err");
  EXPECT_EQ(LoadModelFile(dir_ + "/m2.safetensors")->version, model->version);

  ASSERT_EQ(Run(absl::StrCat("evaluate --dataset ", dir_, "/d.tpds --weights ", dir_,
                             "/m.safetensors --json ", dir_, "/t.json")),
            0)
      << Slurp(dir_ + "/err");
  const std::string table = Slurp(dir_ + "/out");
  EXPECT_NE(table.find("| cnn_lstm"), std::string::npos) << table;
  EXPECT_NE(table.find("| constant_velocity | 36 |"), std::string::npos) << table;
  EXPECT_NE(table.find("Phase: during"), std::string::npos) << table;
  EXPECT_NE(Slurp(dir_ + "/t.json").find("\"by_phase\""), std::string::npos);

  ASSERT_EQ(Run(absl::StrCat("plot --dataset ", dir_, "/d.tpds --weights ", dir_,
                             "/m.safetensors --out-dir ", dir_)),
            0)
      << Slurp(dir_ + "/err");
  for (const char* phase : {"before", "during", "after"}) {
    const std::string svg = Slurp(absl::StrCat(dir_, "/fig_", phase, ".svg"));
    EXPECT_EQ(svg.rfind("<svg", 0), 0u) << phase;
    EXPECT_NE(svg.find("cnn_lstm"), std::string::npos) << phase;
    EXPECT_NE(svg.find("</svg>"), std::string::npos) << phase;
  }
}

TEST_F(CliTest, BadFlagsAreNamed) {
  EXPECT_EQ(Run(absl::StrCat("train --dataset ", dir_, "/d.tpds --arch lstm9 --out ", dir_, "/x")),
            1);
  EXPECT_NE(Slurp(dir_ + "/err").find("lstm9"), std::string::npos) << Slurp(dir_ + "/err");
  EXPECT_EQ(Run(absl::StrCat("train --dataset ", dir_, "/missing.tpds --arch cnn_lstm --out ", dir_,
                             "/x")),
            1);
  EXPECT_NE(Slurp(dir_ + "/err").find("missing.tpds"), std::string::npos);
  EXPECT_EQ(Run(absl::StrCat("train --dataset ", dir_, "/d.tpds --arch cnn_lstm")), 2);
  EXPECT_EQ(Run(absl::StrCat("train --dataset ", dir_, "/d.tpds --arch cnn_lstm --epochs 0 --out ",
                             dir_, "/x")),
            1);
  EXPECT_EQ(Run(absl::StrCat("evaluate --dataset ", dir_, "/d.tpds --weights ", dir_, "/d.tpds")),
            1);
  EXPECT_EQ(Run(absl::StrCat("plot --dataset ", dir_, "/d.tpds --vehicle 999999")), 1);
  EXPECT_NE(Slurp(dir_ + "/err").find("999999"), std::string::npos);
}

}  // namespace
}  // namespace trajpred
