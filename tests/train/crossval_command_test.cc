// `trajpred crossval` beyond its folds: the neighbour channel closed (vehicle_masked), more
// training data in every fold (--mix), another file's test pieces (--extra_test), weights tested
// as they are (--init with --epochs 0) and the bf16 rows.
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "model/core/predictor.h"
#include "model/core/scene_layout.h"
#include "model/dataset/dataset_file.h"
#include "model/training/evaluation.h"
#include "model/training/synthetic_dataset.h"
#include "model/weights/model_file.h"
#include "nlohmann/json.hpp"
#include "tests/train/trajpred_cli.h"

namespace trajpred {
namespace {

using ::testing::HasSubstr;
using testing::Slurp;

// Six egos whose pieces hold the other egos as neighbours (slot s of ego v: ego 1 + (v + s) % 6),
// as in real traffic, where every vehicle is some other's neighbour.
Dataset Ring(int pieces, uint64_t seed) {
  Dataset d = SyntheticDataset(pieces, seed, 0.3, 6);
  for (PieceInfo& p : d.pieces) {
    for (int s = 0; s < kSlots; ++s) {
      if (s != kEgoSlot) p.neighbour_ids[s] = 1 + (p.vehicle_id + s) % 6;
    }
  }
  return d;
}

class CrossvalCommandTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::FreshTestDirectory().string();
    ASSERT_TRUE(WriteDatasetFile(dir_ + "/d.tpds", Ring(120, 3)).ok());
  }
  int Run(const std::string& args) { return testing::RunTrajpred(args, dir_); }
  nlohmann::json Crossval(const std::string& args) {
    const std::string json = dir_ + "/k.json";
    std::filesystem::remove(json);
    EXPECT_EQ(Run(absl::StrCat("crossval --dataset ", dir_, "/d.tpds --folds 3 --epochs 1 ",
                               "--crossval_json ", json, " ", args)),
              0)
        << Slurp(dir_ + "/err");
    return nlohmann::json::parse(Slurp(json), nullptr, /*allow_exceptions=*/false);
  }
  static std::vector<double> Fold5s(const nlohmann::json& json, const std::string& model) {
    std::vector<double> out;
    for (const nlohmann::json& m : json["models"]) {
      if (m["model"] != model) continue;
      for (const nlohmann::json& f : m["folds"]) out.push_back(f["rmse_m"][4].get<double>());
    }
    return out;
  }
  std::string dir_;
};

// Masking the test egos out of the training scenes changes what the interaction model learns
// from, and nothing of an ego-only model's training.
TEST_F(CrossvalCommandTest, TheMaskedProtocolEmptiesTheTestEgosSlotsInTraining) {
  const nlohmann::json open = Crossval("--archs vanilla_lstm,cnn_lstm");
  const nlohmann::json closed = Crossval("--archs vanilla_lstm,cnn_lstm --protocol vehicle_masked");
  ASSERT_TRUE(open.is_object() && closed.is_object());
  EXPECT_EQ(closed["protocol"], "vehicle_masked");
  ASSERT_EQ(closed["fold_masking"].size(), 3u);
  for (const nlohmann::json& f : closed["fold_masking"]) {
    // Two egos of six in each test fold: every training piece holds one of them somewhere.
    EXPECT_EQ(f["training_pieces_touched"], f["train_pieces"]);
    EXPECT_GT(f["slots_emptied"].get<int64_t>(), f["train_pieces"].get<int64_t>());
  }
  EXPECT_THAT(Slurp(dir_ + "/out"), HasSubstr("slots of the test egos emptied"));
  EXPECT_EQ(Fold5s(open, "vanilla_lstm"), Fold5s(closed, "vanilla_lstm"));
  EXPECT_NE(Fold5s(open, "cnn_lstm"), Fold5s(closed, "cnn_lstm"));
  EXPECT_EQ(Fold5s(open, "constant_velocity"), Fold5s(closed, "constant_velocity"));
  EXPECT_FALSE(open.contains("fold_masking"));
}

// --mix adds another file's training pieces to every fold and never tests them.
TEST_F(CrossvalCommandTest, MixedDataJoinsEveryFoldsTraining) {
  Dataset sim = SyntheticDataset(50, 8, 0.4, 10);
  ASSERT_TRUE(WriteDatasetFile(dir_ + "/sim.tpds", sim).ok());
  size_t sim_train = 0;
  for (const PieceInfo& p : sim.pieces) sim_train += p.split == Split::kTrain;
  const nlohmann::json alone = Crossval("--archs vanilla_lstm");
  const nlohmann::json mixed =
      Crossval(absl::StrCat("--archs vanilla_lstm --mix ", dir_, "/sim.tpds:2 --dataset_weight 1"));
  ASSERT_TRUE(alone.is_object() && mixed.is_object());
  ASSERT_EQ(mixed["mix"].size(), 1u);
  EXPECT_EQ(mixed["mix"][0]["train_pieces"], sim_train);
  EXPECT_EQ(mixed["mix"][0]["weight"], 2.0);
  EXPECT_EQ(mixed["pieces"], 120);
  for (size_t f = 0; f < 3; ++f) {
    const nlohmann::json& a = alone["models"][0]["folds"][f];
    const nlohmann::json& m = mixed["models"][0]["folds"][f];
    EXPECT_EQ(m["test_pieces"], a["test_pieces"]);
    EXPECT_EQ(m["train_pieces"].get<size_t>(), a["train_pieces"].get<size_t>() + sim_train);
  }
  EXPECT_NE(Fold5s(alone, "vanilla_lstm"), Fold5s(mixed, "vanilla_lstm"));
  EXPECT_THAT(Slurp(dir_ + "/out"), HasSubstr("trained with --mix"));
  EXPECT_EQ(Run(absl::StrCat("crossval --dataset ", dir_, "/d.tpds --mix ", dir_, "/sim.tpds")), 2);
  EXPECT_THAT(Slurp(dir_ + "/err"), HasSubstr("FILE:WEIGHT"));
  EXPECT_EQ(Run(absl::StrCat("crossval --dataset ", dir_, "/d.tpds --mix ", dir_,
                             "/sim.tpds:1 --dataset_weight -1")),
            2);
  EXPECT_THAT(Slurp(dir_ + "/err"), HasSubstr("--dataset_weight must be finite and ≥ 0, got -1"));
  EXPECT_EQ(Run(absl::StrCat("crossval --dataset ", dir_, "/d.tpds --protocol masked")), 2);
  EXPECT_THAT(Slurp(dir_ + "/err"),
              HasSubstr("vehicle, vehicle_masked or time_blocked, got 'masked'"));
}

// --extra_test: every fold's models on another file's test pieces; the baseline's figure is that
// of one evaluation of those pieces.
TEST_F(CrossvalCommandTest, AnotherFilesTestPiecesAreTestedByEveryFold) {
  const Dataset other = SyntheticDataset(40, 11, 0.5, 8);
  ASSERT_TRUE(WriteDatasetFile(dir_ + "/other.tpds", other).ok());
  const nlohmann::json json =
      Crossval(absl::StrCat("--archs vanilla_lstm --extra_test ", dir_, "/other.tpds"));
  ASSERT_TRUE(json.is_object());
  const nlohmann::json& extra = json["extra_test"];
  const std::vector<size_t> test = PiecesOf(other, Split::kTest);
  EXPECT_EQ(extra["test_pieces"], test.size());
  ASSERT_EQ(extra["models"].size(), 2u);
  EXPECT_EQ(extra["models"][0]["model"], "vanilla_lstm");
  const nlohmann::json& cv = extra["models"][1];
  ASSERT_EQ(cv["model"], "constant_velocity");
  const Rmse direct = *EvaluatePieces(*MakeConstantVelocityPredictor(), other, test);
  for (int h = 0; h < kHorizons; ++h) {
    EXPECT_NEAR(cv["mean_m"][h].get<double>(), direct.metres[h], 1e-9);
    EXPECT_EQ(cv["sd_m"][h].get<double>(), 0.0);
  }
  EXPECT_THAT(Slurp(dir_ + "/out"), HasSubstr("test pieces of "));
  EXPECT_EQ(Run(absl::StrCat("crossval --dataset ", dir_, "/d.tpds --extra_test ", dir_,
                             "/missing.tpds")),
            1);
  EXPECT_THAT(Slurp(dir_ + "/err"), HasSubstr("missing.tpds"));
}

// --init with --epochs 0 tests the weights as they are: each piece is held out once, so the
// pooled figure is the init's own RMSE over every piece.
TEST_F(CrossvalCommandTest, ZeroEpochsFromAnInitTestTheInitAsItIs) {
  ASSERT_EQ(Run(absl::StrCat("train --dataset ", dir_, "/d.tpds --arch cnn_lstm --epochs 1 ",
                             "--quiet --out ", dir_, "/pre.safetensors")),
            0);
  const nlohmann::json json = Crossval(absl::StrCat(
      "--archs cnn_lstm --recipe improved --epochs 0 --init ", dir_, "/pre.safetensors"));
  ASSERT_TRUE(json.is_object());
  absl::StatusOr<LoadedModel> pre = LoadModelFile(dir_ + "/pre.safetensors");
  ASSERT_TRUE(pre.ok());
  absl::StatusOr<Dataset> d = ReadDatasetFile(dir_ + "/d.tpds");
  std::vector<size_t> every(d->size());
  for (size_t i = 0; i < every.size(); ++i) every[i] = i;
  const Rmse direct = *EvaluatePieces(*pre->predictor, *d, every);
  for (int h = 0; h < kHorizons; ++h) {
    EXPECT_NEAR(json["models"][0]["pooled_m"][h].get<double>(), direct.metres[h], 1e-6);
  }
  for (const nlohmann::json& f : json["models"][0]["folds"]) EXPECT_EQ(f["epochs_run"], 0);
  EXPECT_EQ(Run(absl::StrCat("crossval --dataset ", dir_, "/d.tpds --epochs 0")), 2);
  EXPECT_THAT(Slurp(dir_ + "/err"), HasSubstr("needs --init"));
}

// --output_base: recorded in the weights; a wrong name and an init of the other base are refused
// naming what is wrong.
TEST_F(CrossvalCommandTest, TheOutputBaseIsAFlagRecordedInTheWeights) {
  ASSERT_EQ(
      Run(absl::StrCat("train --dataset ", dir_, "/d.tpds --arch vanilla_lstm --epochs 1 ",
                       "--quiet --output_base constant_velocity --out ", dir_, "/cv.safetensors")),
      0)
      << Slurp(dir_ + "/err");
  absl::StatusOr<LoadedModel> cv = LoadModelFile(dir_ + "/cv.safetensors");
  ASSERT_TRUE(cv.ok()) << cv.status();
  EXPECT_EQ(cv->metadata.at(kOutputBaseKey), "constant_velocity");
  EXPECT_EQ(Run(absl::StrCat("train --dataset ", dir_, "/d.tpds --arch vanilla_lstm --quiet ",
                             "--output_base speed --out ", dir_, "/x.safetensors")),
            2);
  EXPECT_THAT(Slurp(dir_ + "/err"), HasSubstr("--output_base"));
  EXPECT_EQ(Run(absl::StrCat("crossval --dataset ", dir_, "/d.tpds --archs vanilla_lstm ",
                             "--epochs 1 --init ", dir_, "/cv.safetensors")),
            1);
  EXPECT_THAT(Slurp(dir_ + "/err"), HasSubstr("relative to constant_velocity"));
  const nlohmann::json json = Crossval(absl::StrCat(
      "--archs vanilla_lstm --output_base constant_velocity --init ", dir_, "/cv.safetensors"));
  ASSERT_TRUE(json.is_object());
  EXPECT_EQ(json["recipe"]["output_base"], "constant_velocity");
}

TEST_F(CrossvalCommandTest, Bf16RowsBesideTheFp32Ones) {
  if (!PrecisionSupported(Precision::kBf16)) {
    EXPECT_EQ(Run(absl::StrCat("crossval --dataset ", dir_, "/d.tpds --also_bf16")), 2);
    EXPECT_THAT(Slurp(dir_ + "/err"), HasSubstr("AVX512_BF16"));
    GTEST_SKIP() << "this CPU has no AVX512_BF16: only the refusal is checked";
  }
  const nlohmann::json json = Crossval("--archs vanilla_lstm --also_bf16");
  ASSERT_TRUE(json.is_object());
  ASSERT_EQ(json["models"].size(), 3u);
  EXPECT_EQ(json["models"][0]["model"], "vanilla_lstm");
  EXPECT_EQ(json["models"][1]["model"], "vanilla_lstm/bf16");
  EXPECT_EQ(json["models"][2]["model"], "constant_velocity");
  const std::vector<double> fp32 = Fold5s(json, "vanilla_lstm"),
                            bf16 = Fold5s(json, "vanilla_lstm/bf16");
  ASSERT_EQ(bf16.size(), 3u);
  for (size_t f = 0; f < 3; ++f) EXPECT_NEAR(bf16[f], fp32[f], 0.05 * fp32[f]) << f;
}

}  // namespace
}  // namespace trajpred
