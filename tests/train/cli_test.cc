// End to end through the `trajpred` binary: train → evaluate → plot on a small synthetic
// dataset file, predict on the client's scene file, what the weights record of their origin,
// and the errors a user gets for bad flags or unusable results.
#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "model/core/model_params.h"
#include "model/core/predictor.h"
#include "model/core/scene_layout.h"
#include "model/core/trained_range.h"
#include "model/dataset/dataset_file.h"
#include "model/dataset/provenance.h"
#include "model/training/evaluation.h"
#include "model/training/synthetic_dataset.h"
#include "model/weights/model_file.h"
#include "nlohmann/json.hpp"
#include "tests/train/trajpred_cli.h"
#include "util/version.h"

namespace trajpred {
namespace {

using testing::Slurp;

class CliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::FreshTestDirectory().string();
    ASSERT_TRUE(WriteDatasetFile(dir_ + "/d.tpds", SyntheticDataset(120, 3, 0.3, 6)).ok());
  }
  // Runs `trajpred ARGS`, returns the exit code; stdout and stderr go to dir_/out, dir_/err.
  int Run(const std::string& args) { return testing::RunTrajpred(args, dir_); }
  std::string dir_;
};

using ::testing::HasSubstr;

// The scene file the client's README uses.
constexpr char kExampleScene[] = TRAJPRED_SOURCE_DIR "/examples/scene.json";
using ::testing::Not;

// The rows "t x y dx dy" of `trajpred predict`'s table.
std::vector<std::vector<double>> PredictRows(const std::string& out) {
  std::vector<std::vector<double>> rows;
  for (absl::string_view line : absl::StrSplit(out, '\n')) {
    std::vector<std::string> cells = absl::StrSplit(line, ' ', absl::SkipWhitespace());
    std::vector<double> row;
    for (const std::string& c : cells) {
      char* end = nullptr;
      const double v = std::strtod(c.c_str(), &end);
      if (end == c.c_str() || *end != '\0') break;
      row.push_back(v);
    }
    if (row.size() == 5) rows.push_back(row);
  }
  return rows;
}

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
  EXPECT_FALSE(TrainedWithEmptySlots(model->metadata));  // every piece complete
  // Provenance: the dataset by its pieces and a path that is not this machine's, the trainer by
  // its version and commit.
  absl::StatusOr<Dataset> dataset = ReadDatasetFile(dir_ + "/d.tpds");
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  EXPECT_EQ(model->metadata["dataset_sha256"], DatasetSha256(*dataset));
  EXPECT_EQ(model->metadata["dataset"], RecordedPath(dir_ + "/d.tpds"));
  EXPECT_FALSE(std::filesystem::path(model->metadata["dataset"]).is_absolute());
  EXPECT_EQ(model->metadata["trainer_version"], ProjectVersion());
  EXPECT_EQ(model->metadata["trainer_commit"], GitCommit());

  // A dataset written with an absolute source path (as older builds did) is not passed on.
  Dataset absolute = *dataset;
  absolute.sources[0].path = "/home/someone/data/x.csv";
  ASSERT_TRUE(WriteDatasetFile(dir_ + "/abs.tpds", absolute).ok());
  ASSERT_EQ(Run(absl::StrCat("train --dataset ", dir_, "/abs.tpds --arch vanilla_lstm --epochs 1 ",
                             "--quiet --out ", dir_, "/abs.safetensors")),
            0)
      << Slurp(dir_ + "/err");
  const std::string sources = LoadModelFile(dir_ + "/abs.safetensors")->metadata["dataset_sources"];
  EXPECT_THAT(sources, HasSubstr("\"path\":\"x.csv\""));
  EXPECT_THAT(sources, Not(HasSubstr("/home")));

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

  // Two weights files as a comma list: two rows besides the baseline.
  ASSERT_EQ(Run(absl::StrCat("evaluate --dataset=", dir_, "/d.tpds --subset=train --weights=", dir_,
                             "/m.safetensors,", dir_, "/m2.safetensors")),
            0)
      << Slurp(dir_ + "/err");
  EXPECT_THAT(Slurp(dir_ + "/out"), HasSubstr("on the train pieces"));
  EXPECT_THAT(Slurp(dir_ + "/out"),
              HasSubstr(absl::StrCat("| cnn_lstm (", dir_, "/m2.safetensors)")));

  // In bf16 where the CPU has it (a failure naming the feature elsewhere), with each file's
  // distance from its fp32 answers over every piece.
  const int bf16 = Run(absl::StrCat("evaluate --dataset=", dir_, "/d.tpds --precision=bf16 ",
                                    "--weights=", dir_, "/m.safetensors --json=", dir_, "/b.json"));
  if (PrecisionSupported(Precision::kBf16)) {
    ASSERT_EQ(bf16, 0) << Slurp(dir_ + "/err");
    EXPECT_THAT(Slurp(dir_ + "/out"), HasSubstr("the weights files in bf16"));
    EXPECT_THAT(Slurp(dir_ + "/out"), HasSubstr("bf16 against fp32, the distance"));
    EXPECT_THAT(Slurp(dir_ + "/b.json"), HasSubstr("\"bf16_against_fp32\""));
    EXPECT_THAT(Slurp(dir_ + "/b.json"), HasSubstr("\"precision\": \"bf16\""));
  } else {
    EXPECT_EQ(bf16, 1);
    EXPECT_THAT(Slurp(dir_ + "/err"), HasSubstr("AVX512_BF16"));
  }

  // The figures' directory is created, parents included.
  const std::string figs = dir_ + "/figs/deeper";
  ASSERT_FALSE(std::filesystem::exists(dir_ + "/figs"));
  ASSERT_EQ(Run(absl::StrCat("plot --dataset ", dir_, "/d.tpds --weights ", dir_,
                             "/m.safetensors --out_dir ", figs)),
            0)
      << Slurp(dir_ + "/err");
  for (const char* phase : {"before", "during", "after"}) {
    const std::string svg = Slurp(absl::StrCat(figs, "/fig_", phase, ".svg"));
    EXPECT_EQ(svg.rfind("<svg", 0), 0u) << phase;
    EXPECT_NE(svg.find("cnn_lstm"), std::string::npos) << phase;
    EXPECT_NE(svg.find("</svg>"), std::string::npos) << phase;
  }
}

// A dataset with empty slots: train learns them and says so in the weights, evaluate gives the
// models the masks and splits its table by present neighbours and by lane.
TEST_F(CliTest, MaskedDatasetTrainsWithEmptySlotsAndEvaluatesByNeighbours) {
  Dataset d = SyntheticDataset(120, 3, 0.3, 6);
  for (size_t i = 0; i < d.size(); ++i) {
    PieceInfo& p = d.pieces[i];
    p.lane = 1 + static_cast<int32_t>(i % 4);
    if (i % 3 == 1) p.slots &= ~(SlotBit(0) | SlotBit(1) | SlotBit(2));  // no left lane
    if (i % 3 == 2) p.slots &= ~SlotBit(5);                              // no leader
  }
  ASSERT_TRUE(WriteDatasetFile(dir_ + "/masked.tpds", d).ok());
  for (const char* arch : {"cnn_lstm", "vanilla_lstm"}) {
    ASSERT_EQ(Run(absl::StrCat("train --dataset ", dir_, "/masked.tpds --arch ", arch,
                               " --epochs 1 --quiet --out ", dir_, "/", arch, ".safetensors")),
              0)
        << Slurp(dir_ + "/err");
    absl::StatusOr<LoadedModel> model =
        LoadModelFile(absl::StrCat(dir_, "/", arch, ".safetensors"));
    ASSERT_TRUE(model.ok()) << model.status();
    EXPECT_EQ(model->metadata[kEmptySlotsKey], kEmptySlotsTrained) << arch;
  }
  ASSERT_EQ(Run(absl::StrCat("evaluate --dataset ", dir_, "/masked.tpds --weights ", dir_,
                             "/cnn_lstm.safetensors,", dir_, "/vanilla_lstm.safetensors --json ",
                             dir_, "/t.json")),
            0)
      << Slurp(dir_ + "/err");
  const std::string table = Slurp(dir_ + "/out");
  // The 36 test pieces (the last 30 %) have 8, 5 and 7 present neighbours, 12 each.
  EXPECT_THAT(table, HasSubstr("By number of present neighbours"));
  EXPECT_THAT(table, HasSubstr("| 5 | 12 | constant_velocity |"));
  EXPECT_THAT(table, HasSubstr(absl::StrCat("| 7 | 12 | cnn_lstm (", dir_, "/cnn_lstm")));
  EXPECT_THAT(table, HasSubstr("| 4 | 9 | constant_velocity |"));
  const nlohmann::json json = nlohmann::json::parse(Slurp(dir_ + "/t.json"));
  const nlohmann::json& cnn = json["models"][0];
  EXPECT_EQ(cnn["by_present_neighbours"].size(), 3u);
  EXPECT_EQ(cnn["by_lane"].size(), 4u);
  // The table's figures are those of the model given the masks.
  const LoadedModel model = *LoadModelFile(dir_ + "/cnn_lstm.safetensors");
  std::vector<size_t> five;
  for (size_t i = 0; i < d.size(); ++i) {
    if (d.pieces[i].split == Split::kTest && PresentNeighbours(d.pieces[i].slots) == 5) {
      five.push_back(i);
    }
  }
  const Rmse masked = *EvaluatePieces(*model.predictor, d, five, SlotMasksOf(d));
  const Rmse unmasked = *EvaluatePieces(*model.predictor, d, five);
  for (int h = 0; h < kHorizons; ++h) {
    EXPECT_NEAR(cnn["by_present_neighbours"]["5"]["rmse_m"][h].get<double>(), masked.metres[h],
                1e-12);
    EXPECT_NE(masked.metres[h], unmasked.metres[h]);
  }
}

// Pieces whose lane is unknown (synthetic ones here, as in a file of version 1): evaluate says so
// instead of a lane table, and a complete dataset has no table by neighbours.
TEST_F(CliTest, EvaluateSaysWhenThePiecesRecordNoLane) {
  ASSERT_EQ(Run(absl::StrCat("evaluate --dataset ", dir_, "/d.tpds")), 0) << Slurp(dir_ + "/err");
  EXPECT_THAT(Slurp(dir_ + "/out"), HasSubstr("By lane: none, the pieces do not record"));
  EXPECT_THAT(Slurp(dir_ + "/out"), Not(HasSubstr("present neighbours")));
}

TEST_F(CliTest, BadFlagsAreNamed) {
  // Usage errors (exit 2) name the flag.
  const std::string io = absl::StrCat(" --dataset ", dir_, "/d.tpds --out ", dir_, "/x");
  for (const auto& [args, named] : std::vector<std::pair<std::string, std::string>>{
           {absl::StrCat("train", io, " --arch lstm9"), "lstm9"},
           {absl::StrCat("train", io), "--arch"},
           {absl::StrCat("train --dataset ", dir_, "/d.tpds --arch cnn_lstm"), "--out"},
           {absl::StrCat("train", io, " --arch cnn_lstm --epochs 0"), "--epochs"},
           {absl::StrCat("train", io, " --arch cnn_lstm --epochs 2147483648"), "--epochs"},
           {absl::StrCat("train", io, " --arch cnn_lstm --batch 65537"), "--batch"},
           {absl::StrCat("train", io, " --arch cnn_lstm --lr nan"), "--lr"},
           {absl::StrCat("train", io, " --arch cnn_lstm --lr 0"), "--lr"},
           {absl::StrCat("train", io, " --arch cnn_lstm --seed -1"), "--seed"},
           {absl::StrCat("train", io, " --arch cnn_lstm --ngsim x"), "--ngsim"},
           {absl::StrCat("train", io, " --arch cnn_lstm --recipe fast"), "--recipe"},
           {absl::StrCat("train", io, " --arch cnn_lstm --early_stopping 3"), "--early_stopping"},
           {absl::StrCat("train", io, " --arch cnn_lstm --validation 1"), "--validation"},
           {absl::StrCat("train", io, " --arch cnn_lstm --weight_decay -1"), "--weight_decay"},
           {absl::StrCat("train", io, " --arch cnn_lstm --neighbour_noise inf"),
            "--neighbour_noise"},
           {absl::StrCat("train", io, " --arch cnn_lstm --freeze ego,social"),
            "encoder, ego, interaction, decoder"},
           {absl::StrCat("train", io, " --arch cnn_lstm --lr_scale decoder=0"), "--lr_scale"},
           {absl::StrCat("train", io, " --arch cnn_lstm --freeze ego --lr_scale ego=0.1"),
            "--lr_scale"},
           {absl::StrCat("train", io, " --arch cnn_lstm --mix ", dir_, "/d.tpds:1"), "--mix"},
           {absl::StrCat("train --out ", dir_, "/x --arch cnn_lstm --mix ", dir_, "/d.tpds"),
            "--mix"},
           {absl::StrCat("crossval --dataset ", dir_, "/d.tpds --folds 1"), "--folds"},
           {absl::StrCat("crossval --dataset ", dir_, "/d.tpds --archs cnn_lstm,cnn_lstm"),
            "--archs"},
           {absl::StrCat("crossval --dataset ", dir_, "/d.tpds --archs constant_velocity"),
            "--archs"},
           {absl::StrCat("crossval --dataset ", dir_, "/d.tpds --jobs 0"), "--jobs"},
           {absl::StrCat("crossval --dataset ", dir_, "/d.tpds --train_min_neighbours 9"),
            "--train_min_neighbours"},
           {absl::StrCat("crossval --dataset ", dir_, "/d.tpds --protocol time"), "--protocol"},
           {absl::StrCat("evaluate --dataset ", dir_, "/d.tpds --subset all"), "--subset"},
           {absl::StrCat("evaluate --dataset ", dir_, "/d.tpds --weights a b"), "'b'"},
           {"evaluate", "--dataset"},
           {absl::StrCat("plot --dataset ", dir_, "/d.tpds --vehicle -3"), "--vehicle"},
           {"predict --weights a,b", "--weights"},
           {"predict --bogus 1", "--bogus"},
           {"predict --precision fp16", "--precision: precision 'fp16' is not fp32 or bf16"},
           {absl::StrCat("evaluate --dataset ", dir_, "/d.tpds --precision bf"),
            "--precision: precision 'bf' is not fp32 or bf16"},
       }) {
    EXPECT_EQ(Run(args), 2) << args;
    EXPECT_THAT(Slurp(dir_ + "/err"), HasSubstr(named)) << args;
  }
  // Failures (exit 1) name the file or value.
  EXPECT_EQ(Run(absl::StrCat("train --dataset ", dir_, "/missing.tpds --arch cnn_lstm --out ", dir_,
                             "/x")),
            1);
  EXPECT_THAT(Slurp(dir_ + "/err"), HasSubstr("missing.tpds"));
  EXPECT_EQ(Run(absl::StrCat("evaluate --dataset ", dir_, "/d.tpds --weights ", dir_, "/d.tpds")),
            1);
  EXPECT_EQ(Run(absl::StrCat("plot --dataset ", dir_, "/d.tpds --vehicle 999999")), 1);
  EXPECT_THAT(Slurp(dir_ + "/err"), HasSubstr("999999"));
}

TEST_F(CliTest, ImprovedRecipeValidatesStopsEarlyAndRecordsItself) {
  ASSERT_EQ(Run(absl::StrCat("train --dataset ", dir_, "/d.tpds --arch vanilla_lstm --recipe ",
                             "improved --epochs 3 --quiet --out ", dir_, "/m.safetensors --csv ",
                             dir_, "/log.csv")),
            0)
      << Slurp(dir_ + "/err");
  const std::string csv = Slurp(dir_ + "/log.csv");
  EXPECT_EQ(csv.rfind("epoch,train_loss,seconds,validation_rmse_1s_m", 0), 0u) << csv;
  EXPECT_THAT(Slurp(dir_ + "/err"), HasSubstr("validation RMSE 1–5 s"));
  absl::StatusOr<LoadedModel> model = LoadModelFile(dir_ + "/m.safetensors");
  ASSERT_TRUE(model.ok()) << model.status();
  std::map<std::string, std::string>& m = model->metadata;
  EXPECT_EQ(m["recipe"], "improved");
  EXPECT_EQ(m["epochs"], "3");  // the flag overrides the recipe's 30
  EXPECT_EQ(m["early_stopping"], "4");
  EXPECT_EQ(m["validation_fraction"], "0.2");
  EXPECT_EQ(m["optimizer"], "AdamW");
  EXPECT_EQ(m["weight_decay"], "0.01");
  EXPECT_EQ(m["mirror"], "true");
  EXPECT_EQ(m["neighbour_noise_ft"], "1");
  EXPECT_GT(std::stoi(m["validation_pieces"]), 0);
  const int epoch = std::stoi(m["weights_epoch"]);
  EXPECT_GE(epoch, 1);
  EXPECT_LE(epoch, 3);
  EXPECT_TRUE(m.count("validation_rmse_m_1s_to_5s"));
  // A recipe value given as a flag wins over the recipe.
  ASSERT_EQ(Run(absl::StrCat("train --dataset ", dir_, "/d.tpds --arch vanilla_lstm --recipe ",
                             "improved --epochs 1 --mirror=false --quiet --out ", dir_,
                             "/n.safetensors")),
            0)
      << Slurp(dir_ + "/err");
  EXPECT_EQ(LoadModelFile(dir_ + "/n.safetensors")->metadata["mirror"], "false");
  // The paper's protocol stays the default and records itself as such; a value that %g would
  // round is recorded as given, so that the record rebuilds the run.
  ASSERT_EQ(Run(absl::StrCat("train --dataset ", dir_, "/d.tpds --arch vanilla_lstm --epochs 1 ",
                             "--lr 0.0012345678 --quiet --out ", dir_, "/p.safetensors")),
            0);
  absl::StatusOr<LoadedModel> paper = LoadModelFile(dir_ + "/p.safetensors");
  ASSERT_TRUE(paper.ok());
  EXPECT_EQ(paper->metadata["recipe"], "paper");
  EXPECT_EQ(paper->metadata["lr"], "0.0012345678");
  EXPECT_EQ(paper->metadata["optimizer"], "Adam");
  EXPECT_EQ(paper->metadata["weights_epoch"], "1");
  EXPECT_FALSE(paper->metadata.count("validation_pieces"));
}

// Pre-training and fine-tuning: the fine-tuned weights start from the init file, keep a frozen
// group bit for bit, and record the init (its SHA-256 and its own provenance) and the groups.
TEST_F(CliTest, FineTuningFromInitRecordsTheInitAndFreezes) {
  ASSERT_TRUE(WriteDatasetFile(dir_ + "/sim.tpds", SyntheticDataset(90, 8, 0.3, 9)).ok());
  ASSERT_EQ(Run(absl::StrCat("train --dataset ", dir_, "/sim.tpds --arch cnn_lstm --epochs 1 ",
                             "--quiet --out ", dir_, "/pre.safetensors")),
            0)
      << Slurp(dir_ + "/err");
  ASSERT_EQ(Run(absl::StrCat("train --dataset ", dir_, "/d.tpds --arch cnn_lstm --epochs 1 ",
                             "--quiet --init ", dir_, "/pre.safetensors --freeze encoder ",
                             "--lr_scale decoder=0.1 --out ", dir_, "/fine.safetensors")),
            0)
      << Slurp(dir_ + "/err");
  EXPECT_THAT(Slurp(dir_ + "/err"), HasSubstr("Adam's moments start from zero"));
  absl::StatusOr<ModelParamsFile> pre = LoadModelParamsFile(dir_ + "/pre.safetensors");
  absl::StatusOr<ModelParamsFile> fine = LoadModelParamsFile(dir_ + "/fine.safetensors");
  ASSERT_TRUE(pre.ok() && fine.ok());
  std::map<std::string, std::string>& m = fine->metadata;
  EXPECT_EQ(m["init_sha256"], pre->version);
  EXPECT_EQ(m["frozen"], "encoder");
  EXPECT_EQ(m["lr_scale"], "decoder=0.1");
  const nlohmann::json init = nlohmann::json::parse(m["init"]);
  EXPECT_EQ(init["sha256"], pre->version);
  EXPECT_EQ(init["architecture"], "cnn_lstm");
  EXPECT_EQ(init["dataset_sha256"], pre->metadata["dataset_sha256"]);
  EXPECT_EQ(init["recipe"], "paper");
  const TensorMap a = TensorsFromParams(pre->params), b = TensorsFromParams(fine->params);
  for (const char* frozen : {"emb.weight", "emb.bias", "enc.weight_ih_l0", "enc.bias_hh_l0"}) {
    EXPECT_EQ(a.at(frozen).data, b.at(frozen).data) << frozen;
  }
  EXPECT_NE(a.at("dec.weight_ih_l0").data, b.at("dec.weight_ih_l0").data);
  // The init's architecture must be the one trained; both are named.
  EXPECT_EQ(Run(absl::StrCat("train --dataset ", dir_, "/d.tpds --arch fc_lstm --epochs 1 ",
                             "--quiet --init ", dir_, "/pre.safetensors --out ", dir_, "/x")),
            1);
  EXPECT_THAT(Slurp(dir_ + "/err"), HasSubstr("holds cnn_lstm weights"));
  EXPECT_THAT(Slurp(dir_ + "/err"), HasSubstr("fc_lstm"));
  // vanilla_lstm has no interaction group.
  EXPECT_EQ(Run(absl::StrCat("train --dataset ", dir_, "/d.tpds --arch vanilla_lstm --epochs 1 ",
                             "--quiet --freeze interaction --out ", dir_, "/x")),
            1);
  EXPECT_THAT(Slurp(dir_ + "/err"), HasSubstr("encoder, ego, decoder"));
}

TEST_F(CliTest, MixedTrainingRecordsItsInputsAndWeights) {
  ASSERT_TRUE(WriteDatasetFile(dir_ + "/sim.tpds", SyntheticDataset(90, 8, 0.3, 9)).ok());
  ASSERT_EQ(
      Run(absl::StrCat("train --mix ", dir_, "/sim.tpds:0.25,", dir_, "/d.tpds:0.75 ",
                       "--arch vanilla_lstm --epochs 1 --quiet --out ", dir_, "/mix.safetensors")),
      0)
      << Slurp(dir_ + "/err");
  absl::StatusOr<LoadedModel> model = LoadModelFile(dir_ + "/mix.safetensors");
  ASSERT_TRUE(model.ok()) << model.status();
  const nlohmann::json mix = nlohmann::json::parse(model->metadata["mix"]);
  ASSERT_EQ(mix.size(), 2u);
  EXPECT_EQ(mix[0]["weight"].get<double>(), 0.25);
  EXPECT_EQ(mix[1]["weight"].get<double>(), 0.75);
  EXPECT_EQ(mix[0]["train_pieces"].get<int>(), 63);
  EXPECT_EQ(mix[1]["train_pieces"].get<int>(), 84);
  EXPECT_EQ(mix[1]["pieces_sha256"], DatasetSha256(*ReadDatasetFile(dir_ + "/d.tpds")));
  EXPECT_EQ(model->metadata["train_pieces"], "147");
}

TEST_F(CliTest, CrossvalHoldsEveryPieceOutOnce) {
  ASSERT_EQ(Run(absl::StrCat("crossval --dataset ", dir_, "/d.tpds --folds 3 --archs ",
                             "vanilla_lstm --epochs 1 --jobs 2 --crossval_json ", dir_, "/k.json")),
            0)
      << Slurp(dir_ + "/err");
  const std::string table = Slurp(dir_ + "/out");
  EXPECT_THAT(table, HasSubstr("3-fold vehicle cross-validation"));
  EXPECT_THAT(table, HasSubstr("| vanilla_lstm | "));
  EXPECT_THAT(table, HasSubstr("| constant_velocity | "));
  EXPECT_THAT(table, HasSubstr(" ± "));
  const nlohmann::json json = nlohmann::json::parse(Slurp(dir_ + "/k.json"));
  ASSERT_EQ(json["models"].size(), 2u);
  for (const nlohmann::json& model : json["models"]) {
    ASSERT_EQ(model["folds"].size(), 3u) << model["model"];
    int64_t pieces = 0;
    for (const nlohmann::json& fold : model["folds"]) pieces += fold["test_pieces"].get<int64_t>();
    EXPECT_EQ(pieces, 120) << model["model"];
    EXPECT_EQ(model["mean_m"].size(), 5u);
    EXPECT_LE(model["min_m"][4].get<double>(), model["mean_m"][4].get<double>());
    EXPECT_GE(model["max_m"][4].get<double>(), model["mean_m"][4].get<double>());
  }
  // Six egos in three folds: each model trained on the other two folds' four egos.
  EXPECT_EQ(json["models"][0]["folds"][0]["train_pieces"].get<int64_t>() +
                json["models"][0]["folds"][0]["test_pieces"].get<int64_t>(),
            120);
}

// On a dataset with empty slots and lanes, crossval adds the RMSE by present neighbours and by
// lane, pooled over the folds: each group's pieces add up to the dataset's, and a group's RMSE
// is that of its pieces over every fold.
TEST_F(CliTest, CrossvalPoolsItsFoldsByNeighboursAndLane) {
  Dataset d = SyntheticDataset(120, 3, 0.3, 6);
  for (size_t i = 0; i < d.size(); ++i) {
    PieceInfo& p = d.pieces[i];
    p.lane = 1 + static_cast<int32_t>(i % 2);
    if (i % 3 == 1) p.slots &= ~(SlotBit(0) | SlotBit(1) | SlotBit(2));  // no left lane
  }
  ASSERT_TRUE(WriteDatasetFile(dir_ + "/masked.tpds", d).ok());
  ASSERT_EQ(Run(absl::StrCat("crossval --dataset ", dir_, "/masked.tpds --folds 3 --archs ",
                             "cnn_lstm --epochs 1 --crossval_json ", dir_, "/k.json")),
            0)
      << Slurp(dir_ + "/err");
  const std::string table = Slurp(dir_ + "/out");
  EXPECT_THAT(table, HasSubstr("Pooled over the folds, by present neighbours"));
  EXPECT_THAT(table, HasSubstr("| 8 | 80 | cnn_lstm |"));
  EXPECT_THAT(table, HasSubstr("| 5 | 40 | constant_velocity |"));
  EXPECT_THAT(table, HasSubstr("| 2 | 60 | cnn_lstm |"));
  const nlohmann::json json = nlohmann::json::parse(Slurp(dir_ + "/k.json"));
  // The baseline needs no training: its pooled group figures are those of one evaluation of
  // the whole dataset.
  const nlohmann::json& baseline = json["models"][1];
  ASSERT_EQ(baseline["model"], "constant_velocity");
  std::vector<size_t> five;
  for (size_t i = 0; i < d.size(); ++i) {
    if (PresentNeighbours(d.pieces[i].slots) == 5) five.push_back(i);
  }
  const Rmse direct = *EvaluatePieces(*MakeConstantVelocityPredictor(), d, five, SlotMasksOf(d));
  for (int h = 0; h < kHorizons; ++h) {
    EXPECT_NEAR(baseline["pooled_by_neighbours"]["5"]["rmse_m"][h].get<double>(), direct.metres[h],
                1e-9);
  }
  EXPECT_EQ(baseline["pooled_by_lane"]["1"]["pieces"].get<int64_t>() +
                baseline["pooled_by_lane"]["2"]["pieces"].get<int64_t>(),
            120);
  // Trained on complete scenes only, tested on every piece: each fold fits the 8-neighbour
  // pieces of the other folds (two thirds of them) and is tested on all of its own.
  ASSERT_EQ(Run(absl::StrCat("crossval --dataset ", dir_, "/masked.tpds --folds 3 --archs ",
                             "vanilla_lstm --epochs 1 --train_min_neighbours 8 --crossval_json ",
                             dir_, "/k8.json")),
            0)
      << Slurp(dir_ + "/err");
  EXPECT_THAT(Slurp(dir_ + "/out"), HasSubstr("trained on the pieces with at least 8 present"));
  const nlohmann::json k8 = nlohmann::json::parse(Slurp(dir_ + "/k8.json"));
  EXPECT_EQ(k8["train_min_neighbours"], 8);
  int64_t tested = 0;
  for (const nlohmann::json& fold : k8["models"][0]["folds"]) {
    const int64_t test = fold["test_pieces"].get<int64_t>();
    tested += test;
    EXPECT_LE(fold["train_pieces"].get<int64_t>(), 120 - test);
  }
  EXPECT_EQ(tested, 120);
  int64_t complete = 0;
  for (const PieceInfo& p : d.pieces) complete += PresentNeighbours(p.slots) == 8;
  int64_t fitted = 0;
  for (const nlohmann::json& fold : k8["models"][0]["folds"]) {
    fitted += fold["train_pieces"].get<int64_t>();
  }
  EXPECT_EQ(fitted, 2 * complete);  // each complete piece trains the two folds it is not in
  // A complete dataset without lanes: no table by neighbours, and crossval says why there is
  // none by lane.
  ASSERT_EQ(Run(absl::StrCat("crossval --dataset ", dir_, "/d.tpds --folds 2 --archs ",
                             "vanilla_lstm --epochs 1")),
            0);
  EXPECT_THAT(Slurp(dir_ + "/out"), Not(HasSubstr("present neighbours")));
  EXPECT_THAT(Slurp(dir_ + "/out"), HasSubstr("By lane: none"));
}

// Time blocks: one timeline of 30 egos, each with 10 pieces 3 frames apart, in 3 blocks.
TEST_F(CliTest, CrossvalByTimeBlocksReportsWhatTheGapDrops) {
  Dataset d = SyntheticDataset(300, 4, 0, 30);
  for (size_t i = 0; i < d.size(); ++i) {
    d.pieces[i].vehicle_id = 1 + static_cast<int32_t>(i / 10);
    d.pieces[i].frame = 100 + 3 * static_cast<int32_t>(i);
    // Neighbours that are never egos (the scenes are complete, so every slot has an id).
    for (int s = 0; s < kSlots; ++s) {
      d.pieces[i].neighbour_ids[s] =
          s == kEgoSlot ? d.pieces[i].vehicle_id : 1000 + static_cast<int32_t>(9 * i) + s;
    }
  }
  ASSERT_TRUE(WriteDatasetFile(dir_ + "/t.tpds", d).ok());
  ASSERT_EQ(Run(absl::StrCat("crossval --dataset ", dir_, "/t.tpds --folds 3 --protocol ",
                             "time_blocked --archs vanilla_lstm --epochs 1 --crossval_json ", dir_,
                             "/t.json")),
            0)
      << Slurp(dir_ + "/err");
  EXPECT_THAT(Slurp(dir_ + "/out"), HasSubstr("3-fold time-blocked cross-validation"));
  EXPECT_THAT(Slurp(dir_ + "/err"), HasSubstr("dropped by the gap"));
  const nlohmann::json json = nlohmann::json::parse(Slurp(dir_ + "/t.json"));
  EXPECT_EQ(json["protocol"], "time_blocked");
  ASSERT_EQ(json["fold_splits"].size(), 3u);
  int64_t tested = 0;
  for (const nlohmann::json& f : json["fold_splits"]) {
    tested += f["test_pieces"].get<int64_t>();
    // A window is 80 frames and the gap 80: 53 pieces, 3 frames apart, on each side of a block.
    EXPECT_GE(f["dropped_by_gap"].get<int64_t>(), 53);
  }
  EXPECT_EQ(tested, 300);
  EXPECT_EQ(json["models"][0]["folds"][1]["train_pieces"], json["fold_splits"][1]["train_pieces"]);
  // Every ego of d.tpds is at every time: nothing is left to train on, and the error says so.
  EXPECT_EQ(Run(absl::StrCat("crossval --dataset ", dir_, "/d.tpds --folds 3 --protocol ",
                             "time_blocked --archs vanilla_lstm --epochs 1")),
            1);
  EXPECT_THAT(Slurp(dir_ + "/err"), HasSubstr("leaves no piece to train on"));
}

TEST_F(CliTest, CrossvalStartsEveryFoldFromTheInit) {
  ASSERT_EQ(Run(absl::StrCat("train --dataset ", dir_, "/d.tpds --arch vanilla_lstm --epochs 1 ",
                             "--quiet --out ", dir_, "/pre.safetensors")),
            0);
  ASSERT_EQ(Run(absl::StrCat("crossval --dataset ", dir_, "/d.tpds --folds 2 --archs ",
                             "vanilla_lstm --epochs 1 --freeze encoder --init ", dir_,
                             "/pre.safetensors --crossval_json ", dir_, "/k.json")),
            0)
      << Slurp(dir_ + "/err");
  const nlohmann::json json = nlohmann::json::parse(Slurp(dir_ + "/k.json"));
  EXPECT_EQ(json["init"]["init_sha256"], LoadModelFile(dir_ + "/pre.safetensors")->version);
  EXPECT_EQ(json["recipe"]["frozen"], "encoder");
  EXPECT_EQ(Run(absl::StrCat("crossval --dataset ", dir_, "/d.tpds --folds 2 --archs ",
                             "vanilla_lstm,cnn_lstm --epochs 1 --init ", dir_, "/pre.safetensors")),
            1);
  EXPECT_THAT(Slurp(dir_ + "/err"), HasSubstr("holds vanilla_lstm weights"));
}

TEST_F(CliTest, InSampleEvaluationIsWarnedWithItsCount) {
  // d.tpds cycles its 6 egos through both sides of its split; v.tpds has the same pieces with
  // egos 5 and 6 as its test set.
  Dataset by_vehicle = SyntheticDataset(120, 3, 0.3, 6);
  for (PieceInfo& p : by_vehicle.pieces) {
    p.split = p.vehicle_id >= 5 ? Split::kTest : Split::kTrain;
  }
  ASSERT_TRUE(WriteDatasetFile(dir_ + "/v.tpds", by_vehicle).ok());
  for (const char* d : {"d", "v"}) {
    ASSERT_EQ(Run(absl::StrCat("train --dataset ", dir_, "/", d, ".tpds --arch vanilla_lstm ",
                               "--epochs 1 --quiet --out ", dir_, "/", d, ".safetensors")),
              0)
        << Slurp(dir_ + "/err");
  }
  // Trained on d's training side, every one of d's 36 test pieces has a seen ego.
  ASSERT_EQ(Run(absl::StrCat("evaluate --dataset ", dir_, "/d.tpds --json ", dir_,
                             "/t.json --weights ", dir_, "/d.safetensors")),
            0);
  EXPECT_THAT(Slurp(dir_ + "/err"), HasSubstr("warning: 36 of the 36 test pieces"));
  EXPECT_THAT(Slurp(dir_ + "/t.json"), HasSubstr("\"in_sample_pieces\": 36"));
  // Trained on egos 1–4: its own test set is held out, no warning…
  ASSERT_EQ(Run(absl::StrCat("evaluate --dataset ", dir_, "/v.tpds --json ", dir_,
                             "/t.json --weights ", dir_, "/v.safetensors")),
            0);
  EXPECT_THAT(Slurp(dir_ + "/err"), Not(HasSubstr("warning")));
  EXPECT_THAT(Slurp(dir_ + "/err"), Not(HasSubstr("note")));
  EXPECT_THAT(Slurp(dir_ + "/t.json"), HasSubstr("\"in_sample_pieces\": 0"));
  // …but on d's test pieces, those of egos 1–4 (6 each of the 36) are in-sample.
  ASSERT_EQ(Run(absl::StrCat("evaluate --dataset ", dir_, "/d.tpds --json ", dir_,
                             "/t.json --weights ", dir_, "/v.safetensors")),
            0);
  EXPECT_THAT(Slurp(dir_ + "/err"), HasSubstr("warning: 24 of the 36 test pieces"));
  // Weights that record neither their egos nor this dataset: a note, not silence.
  absl::StatusOr<LoadedModel> v = LoadModelFile(dir_ + "/v.safetensors");
  ASSERT_TRUE(v.ok());
  std::map<std::string, std::string> old = v->metadata;
  old.erase("training_egos");
  ASSERT_TRUE(
      SaveModelFile(dir_ + "/old.safetensors", InitParams(Architecture::kVanillaLstm, 1), old)
          .ok());
  ASSERT_EQ(Run(absl::StrCat("evaluate --dataset ", dir_, "/d.tpds --json ", dir_,
                             "/t.json --weights ", dir_, "/old.safetensors")),
            0);
  EXPECT_THAT(Slurp(dir_ + "/err"), HasSubstr("cannot be told"));
  // A plot of a vehicle the model was trained on says so.
  ASSERT_EQ(Run(absl::StrCat("plot --dataset ", dir_, "/d.tpds --weights ", dir_,
                             "/d.safetensors --out_dir ", dir_, "/figs")),
            0)
      << Slurp(dir_ + "/err");
  EXPECT_THAT(Slurp(dir_ + "/err"), HasSubstr("warning: "));
  EXPECT_THAT(Slurp(dir_ + "/err"), HasSubstr("pieces of the plotted vehicle"));
}

TEST_F(CliTest, HelpListsTheCommandsOwnFlags) {
  ASSERT_EQ(Run("train --help"), 0);
  const std::string help = Slurp(dir_ + "/out");
  EXPECT_THAT(help, HasSubstr("usage: trajpred train"));
  for (const char* flag :
       {"--dataset", "--arch", "--epochs", "recipe paper: 20", "--seed (default: 1)",
        "--recipe (default: paper)", "--early_stopping", "--weight_decay", "--mirror"}) {
    EXPECT_THAT(help, HasSubstr(flag));
  }
  EXPECT_THAT(help, Not(HasSubstr("--ngsim")));
  EXPECT_THAT(help, Not(HasSubstr("--scene")));
  ASSERT_EQ(Run("evaluate --help"), 0);
  EXPECT_THAT(Slurp(dir_ + "/out"), HasSubstr("comma list"));
  ASSERT_EQ(Run("--version"), 0);
  EXPECT_THAT(Slurp(dir_ + "/out"), HasSubstr(absl::StrCat("trajpred ", ProjectVersion())));
  EXPECT_EQ(Run("fly"), 2);
  EXPECT_THAT(Slurp(dir_ + "/err"), HasSubstr("fly"));
}

// A dataset whose egos never change lane (every vehicle an ego) printed three Phase tables of
// dashes; now one line says why there is no table by phase.
TEST_F(CliTest, EvaluateSaysWhyAPhaseHasNoTable) {
  Dataset every = SyntheticDataset(120, 3, 0.3, 6);
  for (PieceInfo& piece : every.pieces) piece.lane_change_frame = -1;
  ASSERT_TRUE(WriteDatasetFile(dir_ + "/every.tpds", every).ok());
  ASSERT_EQ(Run(absl::StrCat("evaluate --dataset ", dir_, "/every.tpds")), 0)
      << Slurp(dir_ + "/err");
  std::string out = Slurp(dir_ + "/out");
  EXPECT_THAT(out, HasSubstr("| constant_velocity | 36 |"));
  EXPECT_THAT(out, HasSubstr("No table by lane-change phase: no test piece's ego changes lane"));
  EXPECT_THAT(out, Not(HasSubstr("Phase:")));

  // Only one phase empty: its heading stays, with the reason in place of a table.
  Dataset before_only = SyntheticDataset(120, 3, 0.3, 6);
  for (PieceInfo& piece : before_only.pieces) piece.lane_change_frame = piece.frame + 100;
  ASSERT_TRUE(WriteDatasetFile(dir_ + "/before.tpds", before_only).ok());
  ASSERT_EQ(Run(absl::StrCat("evaluate --dataset ", dir_, "/before.tpds")), 0)
      << Slurp(dir_ + "/err");
  out = Slurp(dir_ + "/out");
  EXPECT_THAT(out, HasSubstr("Phase: before\n\n| model |"));
  EXPECT_THAT(out, HasSubstr("Phase: during\n\nNo test piece is in this phase."));
}

TEST_F(CliTest, PredictReadsTheClientsSceneFile) {
  ASSERT_EQ(Run(absl::StrCat("predict --scene ", kExampleScene)), 0) << Slurp(dir_ + "/err");
  const std::vector<std::vector<double>> rows = PredictRows(Slurp(dir_ + "/out"));
  ASSERT_EQ(rows.size(), static_cast<size_t>(kFuturePoints)) << Slurp(dir_ + "/out");
  // The example's ego (slot 5, NGSIM vehicle 120) is at (6.17, 214.89) m now, driving ~14 m/s
  // along y: the future is in the file's frame, in metres, and its feet columns are the offsets
  // from the ego.
  EXPECT_DOUBLE_EQ(rows[0][0], 0.5);
  EXPECT_NEAR(rows[0][1], 6.2, 0.5);
  EXPECT_NEAR(rows[0][2], 214.9 + 7.0, 1.0);
  EXPECT_NEAR(rows[9][2], 214.9 + 70, 10.0);
  for (const std::vector<double>& r : rows) {
    EXPECT_NEAR(r[2] - 214.887, r[4] * kMetresPerFoot, 0.01);
  }
  // The same scene through a trained model.
  ASSERT_EQ(Run(absl::StrCat("train --dataset ", dir_, "/d.tpds --arch vanilla_lstm --epochs 1 ",
                             "--quiet --out ", dir_, "/v.safetensors")),
            0)
      << Slurp(dir_ + "/err");
  ASSERT_EQ(Run(absl::StrCat("predict --weights ", dir_, "/v.safetensors --scene ", kExampleScene)),
            0)
      << Slurp(dir_ + "/err");
  EXPECT_THAT(Slurp(dir_ + "/out"), HasSubstr("model: vanilla_lstm"));
  EXPECT_EQ(PredictRows(Slurp(dir_ + "/out")).size(), static_cast<size_t>(kFuturePoints));
}

// A scene file whose nine vehicles (three lanes, 30 m gaps) all drive `speed` m/s with
// `accel` m/s² and `lateral` m/s sideways.
void WriteMotionScene(const std::string& path, double speed, double accel, double lateral) {
  nlohmann::json tracks = nlohmann::json::array();
  for (int s = 0; s < kSlots; ++s) {
    nlohmann::json track = nlohmann::json::array();
    for (int t = 0; t < kHistoryPoints; ++t) {
      const double ago = (kHistoryPoints - 1 - t) * kHistoryStepSeconds;
      track.push_back({5.0 + 3.7 * (s / 3 - 1) - lateral * ago,
                       1000.0 + 30.0 * (s % 3 - 1) - (speed * ago - 0.5 * accel * ago * ago)});
    }
    tracks.push_back(track);
  }
  std::ofstream(path) << nlohmann::json{{"tracks", tracks}}.dump();
}

TEST_F(CliTest, TrainRecordsTheTrainedRangeAndPredictWarnsOutsideIt) {
  ASSERT_EQ(Run(absl::StrCat("train --dataset ", dir_, "/d.tpds --arch vanilla_lstm --epochs 1 ",
                             "--quiet --out ", dir_, "/v.safetensors")),
            0)
      << Slurp(dir_ + "/err");
  absl::StatusOr<LoadedModel> model = LoadModelFile(dir_ + "/v.safetensors");
  ASSERT_TRUE(model.ok()) << model.status();
  // The range of the fitted pieces (the paper's recipe fits every training piece).
  absl::StatusOr<Dataset> data = ReadDatasetFile(dir_ + "/d.tpds");
  ASSERT_TRUE(data.ok());
  const std::vector<size_t> train = PiecesOf(*data, Split::kTrain);
  const std::optional<TrainedRange> expected = MeasureTrainedRange(data->scenes.data(), train);
  ASSERT_TRUE(expected.has_value());
  EXPECT_EQ(model->metadata[kTrainedRangeKey], TrainedRangeJson(*expected));
  ASSERT_TRUE(model->trained_range.has_value());
  EXPECT_EQ(model->trained_range->pieces, static_cast<int64_t>(train.size()));
  const TrainedRange& r = *model->trained_range;

  // The middle of the range: no warning.
  WriteMotionScene(dir_ + "/inside.json", (r.low[0] + r.high[0]) / 2, (r.low[1] + r.high[1]) / 2,
                   (r.low[2] + r.high[2]) / 2);
  ASSERT_EQ(Run(absl::StrCat("predict --weights ", dir_, "/v.safetensors --scene ", dir_,
                             "/inside.json")),
            0)
      << Slurp(dir_ + "/err");
  EXPECT_THAT(Slurp(dir_ + "/err"), Not(HasSubstr("warning")));
  EXPECT_EQ(PredictRows(Slurp(dir_ + "/out")).size(), static_cast<size_t>(kFuturePoints));
  // 15 m/s faster than the range: a warning naming the speed and the range, and
  // the prediction all the same.
  const double fast = std::ceil(r.high[0]) + 15.0;
  WriteMotionScene(dir_ + "/outside.json", fast, (r.low[1] + r.high[1]) / 2,
                   (r.low[2] + r.high[2]) / 2);
  ASSERT_EQ(Run(absl::StrCat("predict --weights ", dir_, "/v.safetensors --scene ", dir_,
                             "/outside.json")),
            0)
      << Slurp(dir_ + "/err");
  EXPECT_THAT(Slurp(dir_ + "/err"),
              HasSubstr(absl::StrFormat("warning: the scene's ego_speed_mps %.2f is outside the "
                                        "trained range [%.2f, %.2f]",
                                        fast, r.low[0], r.high[0])));
  EXPECT_EQ(PredictRows(Slurp(dir_ + "/out")).size(), static_cast<size_t>(kFuturePoints));
  // Weights written before the range was recorded: a note that the scene is not checked.
  std::map<std::string, std::string> old = model->metadata;
  old.erase(kTrainedRangeKey);
  ASSERT_TRUE(
      SaveModelFile(dir_ + "/old.safetensors", InitParams(Architecture::kVanillaLstm, 1), old)
          .ok());
  ASSERT_EQ(Run(absl::StrCat("predict --weights ", dir_, "/old.safetensors --scene ", dir_,
                             "/outside.json")),
            0);
  EXPECT_THAT(Slurp(dir_ + "/err"), HasSubstr("records no trained range"));
  EXPECT_THAT(Slurp(dir_ + "/err"), Not(HasSubstr("warning")));
}

TEST_F(CliTest, PredictRefusesWhatTheServerRefuses) {
  const std::string old_format = dir_ + "/old.json", short_scene = dir_ + "/short.json";
  std::ofstream(old_format) << "{\"scene\": []}";
  std::string eight = Slurp(kExampleScene);
  eight = eight.substr(0, eight.rfind(",\n  [[")) + "\n]}";  // the last track removed
  std::ofstream(short_scene) << eight;
  EXPECT_EQ(Run("predict --scene " + old_format), 1);
  EXPECT_THAT(Slurp(dir_ + "/err"), HasSubstr("\"tracks\""));
  EXPECT_EQ(Run("predict --scene " + short_scene), 1);
  EXPECT_THAT(Slurp(dir_ + "/err"), HasSubstr("8 tracks"));
  EXPECT_EQ(Run("predict --scene " + dir_ + "/none.json"), 1);
  EXPECT_THAT(Slurp(dir_ + "/err"), HasSubstr("none.json"));
}

// A directory aborted the command (an uncaught std::ios_failure) and a FIFO blocked it forever;
// `timeout` bounds the run, so a blocked read fails the test rather than hanging it.
TEST_F(CliTest, PredictRefusesADirectoryOrAFifoAsTheScene) {
  const std::string fifo = dir_ + "/scene.fifo";
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  for (const std::string& scene : {dir_, fifo}) {
    EXPECT_EQ(testing::RunTrajpred("predict --scene " + scene, dir_, {}, /*timeout_s=*/20), 1)
        << scene;
    EXPECT_THAT(Slurp(dir_ + "/err"),
                HasSubstr(absl::StrCat("--scene: '", scene, "' is not a regular file")));
  }
}

TEST_F(CliTest, PredictRefusesANonFiniteFuture) {
  // Weights that pass the loader's canary scene but overflow on a scene of larger coordinates:
  // the input embedding of a vanilla LSTM scaled up until the far scene's embedding is ±inf (and
  // the gates NaN) while the canary's is finite. (Scaling every tensor overflows inside the sums
  // instead, which an FMA kernel keeps finite as ±inf saturating the gates.)
  // Nine tracks 3,000 ft (914 m) long ending at the ego's position now, lanes 12 ft apart.
  std::vector<float> feet(kSceneFloats);
  std::string json = "{\"tracks\": [";
  for (int s = 0; s < kSlots; ++s) {
    absl::StrAppend(&json, s ? "," : "", "[");
    for (int t = 0; t < kHistoryPoints; ++t) {
      const double x = (s / 3 - 1) * 12.0, y = -3000.0 + 200.0 * t;
      feet[SceneIndex(s, t, 0)] = static_cast<float>(x);
      feet[SceneIndex(s, t, 1)] = static_cast<float>(y);
      absl::StrAppend(&json, t ? "," : "", "[", x * kMetresPerFoot, ",", y * kMetresPerFoot, "]");
    }
    absl::StrAppend(&json, "]");
  }
  absl::StrAppend(&json, "]}");
  const std::string weights = dir_ + "/overflow.safetensors";
  bool overflows = false;
  for (float scale = 1e30f; scale < 1e38f && !overflows; scale *= 2) {
    TensorMap tensors = TensorsFromParams(InitParams(Architecture::kVanillaLstm, 1));
    for (float& v : tensors.at("emb.weight").data) v *= scale;
    absl::StatusOr<ModelParams<float>> params =
        ParamsFromTensors(Architecture::kVanillaLstm, tensors);
    ASSERT_TRUE(params.ok()) << params.status();
    ASSERT_TRUE(SaveModelFile(weights, *params, {}).ok());
    if (!LoadModelFile(weights).ok()) continue;  // the canary overflows too
    std::vector<float> future(kFutureFloats);
    ASSERT_TRUE(MakePredictor(*params)->Predict(feet, absl::MakeSpan(future)).ok());
    overflows = !std::isfinite(future[0]);
  }
  ASSERT_TRUE(overflows) << "no scale overflows on the far scene alone";  // the premise
  std::ofstream(dir_ + "/far.json") << json;

  EXPECT_EQ(Run(absl::StrCat("predict --weights ", weights, " --scene ", dir_, "/far.json")), 1);
  EXPECT_THAT(Slurp(dir_ + "/err"), HasSubstr("non-finite"));
  EXPECT_THAT(Slurp(dir_ + "/out"), Not(HasSubstr("nan")));
}

}  // namespace
}  // namespace trajpred
