// The trainer: its forward pass is the served one, runs are bit-for-bit reproducible and
// resumable, training learns, and the evaluation computes the paper's metric.
#include "model/training/trainer.h"

#include <unistd.h>

#include <array>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"
#include "model/core/predictor.h"
#include "model/training/adam.h"
#include "model/training/checkpoint.h"
#include "model/training/evaluation.h"
#include "model/training/model_gradients.h"
#include "model/training/param_tensors.h"
#include "model/training/synthetic_dataset.h"
#include "model/weights/model_file.h"
#include "tests/model/test_util.h"

namespace trajpred {
namespace {

bool BitIdentical(const ModelParams<float>& a, const ModelParams<float>& b) {
  auto ta = ParamTensorsOf(a), tb = ParamTensorsOf(b);
  if (ta.size() != tb.size()) return false;
  for (size_t i = 0; i < ta.size(); ++i) {
    if (ta[i].size != tb[i].size ||
        std::memcmp(ta[i].data, tb[i].data, sizeof(float) * ta[i].size) != 0) {
      return false;
    }
  }
  return true;
}

std::string TempPath(const std::string& name) {
  return (std::filesystem::path(::testing::TempDir()) / absl::StrCat(getpid(), "_", name)).string();
}

TrainOptions Options(Architecture arch, int epochs, uint64_t seed) {
  TrainOptions o;
  o.arch = arch;
  o.epochs = epochs;
  o.seed = seed;
  return o;
}

class PerArchitecture : public ::testing::TestWithParam<Architecture> {};

TEST_P(PerArchitecture, TrainingForwardIsTheServedForward) {
  const Dataset data = SyntheticDataset(5, 3);
  const ModelParams<float> params = InitParams(GetParam(), 5);
  TrainingWorkspace<float> ws;
  std::vector<float> trained(5 * kFutureFloats), served(5 * kFutureFloats);
  LossAndGradients<float>(params, data.scenes.data(), data.futures.data(), 5, ws, nullptr,
                          trained.data());
  ASSERT_TRUE(MakePredictor(params)->Predict(data.scenes, absl::MakeSpan(served)).ok());
  for (size_t i = 0; i < served.size(); ++i) {
    EXPECT_NEAR(trained[i], served[i], 1e-4f * (1 + std::abs(served[i]))) << i;
  }
}

TEST_P(PerArchitecture, TrainingForwardIsTheServedForwardWithEmptySlots) {
  const int n = 18;
  const Dataset data = SyntheticDataset(n, 3);
  const std::vector<SlotMask> masks = testing::RandomMasks(n, 5);
  const ModelParams<float> params = InitParams(GetParam(), 5);
  TrainingWorkspace<float> ws;
  std::vector<float> trained(n * kFutureFloats), served(n * kFutureFloats);
  LossAndGradients<float>(params, data.scenes.data(), masks.data(), data.futures.data(), n, ws,
                          nullptr, trained.data());
  ASSERT_TRUE(MakePredictor(params)->Predict(data.scenes, masks, absl::MakeSpan(served)).ok());
  for (size_t i = 0; i < served.size(); ++i) {
    EXPECT_NEAR(trained[i], served[i], 1e-4f * (1 + std::abs(served[i]))) << i;
  }
}

INSTANTIATE_TEST_SUITE_P(AllNeural, PerArchitecture,
                         ::testing::Values(Architecture::kCnnLstm, Architecture::kFcLstm,
                                           Architecture::kInteractionOnly,
                                           Architecture::kVanillaLstm),
                         [](const auto& info) {
                           return std::string(ArchitectureName(info.param));
                         });

TEST(TrainerTest, RerunsAreBitIdentical) {
  const Dataset data = SyntheticDataset(60, 1);
  TrainOptions o = Options(Architecture::kCnnLstm, 2, 3);
  absl::StatusOr<TrainResult> a = Train(data, o), b = Train(data, o);
  ASSERT_TRUE(a.ok()) << a.status();
  ASSERT_TRUE(b.ok()) << b.status();
  EXPECT_TRUE(BitIdentical(a->params, b->params));
  o.seed = 4;
  absl::StatusOr<TrainResult> c = Train(data, o);
  ASSERT_TRUE(c.ok());
  EXPECT_FALSE(BitIdentical(a->params, c->params)) << "the seed must matter";
}

TEST(TrainerTest, ResumedRunEqualsUninterruptedRun) {
  const Dataset data = SyntheticDataset(40, 2);
  const std::string path = TempPath("resume.ckpt");
  std::filesystem::remove(path);
  TrainOptions o = Options(Architecture::kFcLstm, 1, 9);
  o.checkpoint_path = path;
  ASSERT_TRUE(Train(data, o).ok());  // stops after epoch 1, as if interrupted
  o.epochs = 3;
  absl::StatusOr<TrainResult> resumed = Train(data, o);
  ASSERT_TRUE(resumed.ok()) << resumed.status();
  EXPECT_EQ(resumed->resumed_epochs, 1);
  ASSERT_EQ(resumed->history.size(), 3u);
  o.checkpoint_path.clear();
  absl::StatusOr<TrainResult> straight = Train(data, o);
  ASSERT_TRUE(straight.ok());
  EXPECT_TRUE(BitIdentical(resumed->params, straight->params));
  EXPECT_EQ(resumed->history[2].train_loss, straight->history[2].train_loss);
}

// The history lives in the checkpoint's header: the longest run the trainer allows, every epoch
// monitored and validated with the longest numbers, must fit under the checkpoint's header bound.
TEST(TrainerTest, ACheckpointOfTheMostEpochsReadsBack) {
  Checkpoint c;
  c.params = InitParams(Architecture::kCnnLstm, 1);
  c.adam_m = c.adam_v = c.params;
  c.best = c.params;
  c.run = {{"seed", "1"}};
  const double longest = -1.2345678901234567e-300;
  for (int epoch = 1; epoch <= 100'000; ++epoch) {
    std::array<double, kHorizons> rmse;
    rmse.fill(longest);
    c.history.push_back({epoch, longest, longest, rmse, rmse});
  }
  const std::string path = TempPath("long.ckpt");
  ASSERT_TRUE(SaveCheckpoint(path, c).ok());
  absl::StatusOr<Checkpoint> loaded = LoadCheckpoint(path, c.params);
  std::filesystem::remove(path);
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  ASSERT_EQ(loaded->history.size(), c.history.size());
  EXPECT_EQ(loaded->history.back().validation_rmse, c.history.back().validation_rmse);
}

TEST(TrainerTest, RefusesACheckpointOfAnotherRun) {
  const Dataset data = SyntheticDataset(20, 2);
  const std::string path = TempPath("other.ckpt");
  std::filesystem::remove(path);
  TrainOptions o = Options(Architecture::kVanillaLstm, 1, 1);
  o.checkpoint_path = path;
  ASSERT_TRUE(Train(data, o).ok());
  o.seed = 2;
  absl::StatusOr<TrainResult> r = Train(data, o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("seed"), absl::string_view::npos) << r.status();
}

TEST(TrainerTest, RejectsBadOptionsAndData) {
  Dataset data = SyntheticDataset(10, 2);
  EXPECT_FALSE(Train(data, Options(Architecture::kConstantVelocity, 1, 1)).ok());
  EXPECT_FALSE(Train(data, Options(Architecture::kCnnLstm, 0, 1)).ok());
  TrainOptions no_batch = Options(Architecture::kCnnLstm, 1, 1);
  no_batch.batch = 0;
  EXPECT_FALSE(Train(data, no_batch).ok());
  data.scenes[kSceneFloats * 3 + 5] = std::nanf("");
  absl::StatusOr<TrainResult> r = Train(data, Options(Architecture::kCnnLstm, 1, 1));
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("piece 3"), absl::string_view::npos) << r.status();
}

// Masks go with their pieces: a run with empty slots is reproducible, differs from the run on
// complete scenes, validates with the masks, says it was trained with empty slots, and its
// checkpoint is not resumed by a run with other masks.
TEST(TrainerTest, TrainsWithSlotMasksPerPiece) {
  const Dataset data = SyntheticDataset(60, 1);
  const std::vector<SlotMask> masks = testing::RandomMasks(60, 2);
  TrainOptions o = Options(Architecture::kCnnLstm, 2, 3);
  o.mirror = true;
  o.validation_fraction = 0.2;
  absl::StatusOr<TrainResult> a = Train(data, masks, o), b = Train(data, masks, o);
  ASSERT_TRUE(a.ok()) << a.status();
  ASSERT_TRUE(b.ok()) << b.status();
  EXPECT_TRUE(BitIdentical(a->params, b->params));
  EXPECT_TRUE(a->trained_with_empty_slots);
  absl::StatusOr<TrainResult> complete = Train(data, o);
  ASSERT_TRUE(complete.ok());
  EXPECT_FALSE(complete->trained_with_empty_slots);
  EXPECT_FALSE(BitIdentical(a->params, complete->params));
  absl::StatusOr<TrainResult> all_present = Train(data, std::vector<SlotMask>(60, kAllSlots), o);
  ASSERT_TRUE(all_present.ok());
  EXPECT_FALSE(all_present->trained_with_empty_slots);
  EXPECT_TRUE(BitIdentical(all_present->params, complete->params));

  // The validation RMSE of the last epoch is that of the masked evaluation.
  absl::StatusOr<Rmse> v =
      EvaluatePieces(*MakePredictor(a->params), data, a->validation_pieces, masks);
  ASSERT_TRUE(v.ok());
  ASSERT_TRUE(a->history.back().validation_rmse.has_value());
  EXPECT_EQ((*a->history.back().validation_rmse)[4], v->metres[4]);

  const std::string path = TempPath("masks.ckpt");
  std::filesystem::remove(path);
  o.checkpoint_path = path;
  o.epochs = 1;
  ASSERT_TRUE(Train(data, masks, o).ok());
  o.epochs = 2;
  absl::StatusOr<TrainResult> other = Train(data, o);
  ASSERT_FALSE(other.ok());
  EXPECT_NE(other.status().message().find("slot_masks_sha256"), absl::string_view::npos)
      << other.status();
  absl::StatusOr<TrainResult> resumed = Train(data, masks, o);
  ASSERT_TRUE(resumed.ok()) << resumed.status();
  EXPECT_TRUE(BitIdentical(resumed->params, a->params));
  std::filesystem::remove(path);
}

TEST(TrainerTest, RejectsMasksOfTheWrongCountOrWithoutTheEgo) {
  const Dataset data = SyntheticDataset(10, 2);
  const TrainOptions o = Options(Architecture::kCnnLstm, 1, 1);
  absl::StatusOr<TrainResult> r = Train(data, std::vector<SlotMask>(9, kAllSlots), o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("9 slot masks for a dataset of 10 pieces"),
            absl::string_view::npos)
      << r.status();
  std::vector<SlotMask> masks(10, kAllSlots);
  masks[4] = 0x00f;
  r = Train(data, masks, o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("piece 4: slot 5 (ego) is empty"), absl::string_view::npos)
      << r.status();
  EXPECT_FALSE(Evaluate(*MakeConstantVelocityPredictor(), data, Split::kTest, masks).ok());
}

TEST(TrainerTest, LearnsAndBeatsItsInitialisation) {
  const Dataset data = SyntheticDataset(400, 5, 0.25);
  TrainOptions o = Options(Architecture::kVanillaLstm, 6, 1);
  o.validate = true;
  o.lr = 0.01;  // a few hundred steps only: the paper's 0.001 needs more to move outputs of ~100 ft
  absl::StatusOr<TrainResult> r = Train(data, o);
  ASSERT_TRUE(r.ok()) << r.status();
  absl::StatusOr<Evaluation> before =
      Evaluate(*MakePredictor(InitParams(o.arch, o.seed)), data, Split::kTest);
  absl::StatusOr<Evaluation> after = Evaluate(*MakePredictor(r->params), data, Split::kTest);
  ASSERT_TRUE(before.ok() && after.ok());
  EXPECT_LT(r->history.back().train_loss, 0.5 * r->history.front().train_loss);
  for (int h = 0; h < kHorizons; ++h) EXPECT_LT(after->all.metres[h], before->all.metres[h]) << h;
  ASSERT_TRUE(r->history.back().test_rmse.has_value());
  EXPECT_NEAR((*r->history.back().test_rmse)[4], after->all.metres[4], 1e-9);
}

// A run that early stopping cuts short: a learning rate high enough that the validation error
// turns up within a few epochs on 12 synthetic vehicles.
TrainOptions EarlyStoppingOptions() {
  TrainOptions o = Options(Architecture::kVanillaLstm, 30, 2);
  o.lr = 0.02;
  o.validation_fraction = 0.25;
  o.early_stopping = 2;
  return o;
}

TEST(TrainerTest, EarlyStoppingKeepsTheBestValidationEpochBitForBit) {
  const Dataset data = SyntheticDataset(240, 6, 0.2, 12);
  const TrainOptions o = EarlyStoppingOptions();
  absl::StatusOr<TrainResult> stopped = Train(data, o);
  ASSERT_TRUE(stopped.ok()) << stopped.status();
  const int best = stopped->best_epoch;
  ASSERT_GE(best, 1);
  // It stopped `patience` epochs after the best one, before the last epoch asked for.
  ASSERT_EQ(static_cast<int>(stopped->history.size()), best + o.early_stopping);
  ASSERT_LT(static_cast<int>(stopped->history.size()), o.epochs);
  // The best epoch is the one with the lowest validation score.
  for (const EpochRecord& r : stopped->history) {
    ASSERT_TRUE(r.validation_rmse.has_value()) << r.epoch;
    EXPECT_GE(ValidationScore(*r.validation_rmse),
              ValidationScore(*stopped->history[best - 1].validation_rmse))
        << r.epoch;
  }
  // Validation pieces are whole vehicles, none of them fitted on.
  EXPECT_FALSE(stopped->validation_pieces.empty());
  std::set<int32_t> fitted;
  for (size_t i : stopped->fit_pieces) fitted.insert(data.pieces[i].vehicle_id);
  for (size_t i : stopped->validation_pieces) {
    EXPECT_FALSE(fitted.count(data.pieces[i].vehicle_id)) << i;
  }
  // The weights are those of a run that trained exactly `best` epochs, bit for bit, and not
  // those of the last epoch run.
  TrainOptions up_to_best = o;
  up_to_best.epochs = best;
  up_to_best.early_stopping = 0;
  absl::StatusOr<TrainResult> straight = Train(data, up_to_best);
  ASSERT_TRUE(straight.ok()) << straight.status();
  EXPECT_TRUE(BitIdentical(stopped->params, straight->params));
  TrainOptions to_the_end = up_to_best;
  to_the_end.epochs = static_cast<int>(stopped->history.size());
  absl::StatusOr<TrainResult> last = Train(data, to_the_end);
  ASSERT_TRUE(last.ok());
  EXPECT_FALSE(BitIdentical(stopped->params, last->params));
  EXPECT_EQ(last->best_epoch, to_the_end.epochs) << "without early stopping the last is kept";
}

TEST(TrainerTest, EarlyStoppingResumesFromItsCheckpoint) {
  const Dataset data = SyntheticDataset(240, 6, 0.2, 12);
  const std::string path = TempPath("early.ckpt");
  std::filesystem::remove(path);
  TrainOptions o = EarlyStoppingOptions();
  absl::StatusOr<TrainResult> straight = Train(data, o);
  ASSERT_TRUE(straight.ok());
  o.checkpoint_path = path;
  o.epochs = straight->best_epoch + 1;  // interrupted between the best epoch and the stop
  ASSERT_TRUE(Train(data, o).ok());
  o.epochs = EarlyStoppingOptions().epochs;
  absl::StatusOr<TrainResult> resumed = Train(data, o);
  ASSERT_TRUE(resumed.ok()) << resumed.status();
  EXPECT_EQ(resumed->resumed_epochs, straight->best_epoch + 1);
  EXPECT_EQ(resumed->best_epoch, straight->best_epoch);
  EXPECT_EQ(resumed->history.size(), straight->history.size());
  EXPECT_TRUE(BitIdentical(resumed->params, straight->params));
  std::filesystem::remove(path);
}

TEST(TrainerTest, RejectsBadRegularisationOptions) {
  const Dataset data = SyntheticDataset(40, 2);
  TrainOptions o = Options(Architecture::kVanillaLstm, 1, 1);
  o.early_stopping = 2;  // without a validation set
  EXPECT_FALSE(Train(data, o).ok());
  o.validation_fraction = 1.5;
  EXPECT_FALSE(Train(data, o).ok());
  o = Options(Architecture::kVanillaLstm, 1, 1);
  o.weight_decay = -1;
  EXPECT_FALSE(Train(data, o).ok());
  o.weight_decay = 0;
  o.neighbour_noise_ft = std::nan("");
  EXPECT_FALSE(Train(data, o).ok());
}

TEST(TrainerTest, AugmentationsChangeTheRunAndStayReproducible) {
  const Dataset data = SyntheticDataset(60, 1);
  TrainOptions o = Options(Architecture::kCnnLstm, 2, 3);
  absl::StatusOr<TrainResult> plain = Train(data, o);
  ASSERT_TRUE(plain.ok());
  for (int variant = 0; variant < 2; ++variant) {
    TrainOptions a = o;
    a.mirror = variant == 0;
    if (variant == 1) a.neighbour_noise_ft = 1;
    absl::StatusOr<TrainResult> x = Train(data, a), y = Train(data, a);
    ASSERT_TRUE(x.ok() && y.ok());
    EXPECT_TRUE(BitIdentical(x->params, y->params)) << variant;
    EXPECT_FALSE(BitIdentical(x->params, plain->params)) << variant;
  }
}

TEST(AdamTest, WeightDecayIsDecoupledAsInAdamW) {
  // One step from p with gradient g: p·(1 − lr·wd) − lr·ĝ/(√v̂ + ε), where after one step
  // m̂ = g and v̂ = g², so the Adam part is lr·sign(g) (up to ε).
  ModelParams<float> p = InitParams(Architecture::kVanillaLstm, 1);
  ModelParams<float> g = ZerosLike(p);
  std::vector<ParamTensor<float>> gt = ParamTensorsOf(g);
  for (ParamTensor<float>& t : gt) {
    for (Eigen::Index i = 0; i < t.size; ++i)
      t.data[i] = (i % 3 == 0) ? 0.0f : (i % 2 ? 0.5f : -2.0f);
  }
  const ModelParams<float> before = p;
  Adam adam(p, AdamOptions{.lr = 0.01, .weight_decay = 0.1});
  adam.Step(p, g);
  const ModelParams<float>& after = p;
  const ModelParams<float>& grads = g;
  std::vector<ParamTensor<const float>> pb = ParamTensorsOf(before), pa = ParamTensorsOf(after),
                                        gc = ParamTensorsOf(grads);
  int checked = 0;
  for (size_t t = 0; t < pa.size(); ++t) {
    for (Eigen::Index i = 0; i < pa[t].size; ++i) {
      const double grad = gc[t].data[i];
      const double adam_part = grad == 0 ? 0 : 0.01 * grad / (std::abs(grad) + 1e-8);
      const double expected = pb[t].data[i] * (1 - 0.01 * 0.1) - adam_part;
      ASSERT_NEAR(pa[t].data[i], expected, 1e-6) << pa[t].name << "[" << i << "]";
      ++checked;
    }
  }
  EXPECT_GT(checked, 30000);
  // Without decay the zero-gradient parameters do not move.
  ModelParams<float> q = before;
  Adam plain(q, AdamOptions{.lr = 0.01});
  plain.Step(q, g);
  EXPECT_EQ(ParamTensorsOf(q)[0].data[0], ParamTensorsOf(before)[0].data[0]);
}

TEST(EvaluationTest, RmseAtTheFiveHorizonsInMetres) {
  Dataset data = SyntheticDataset(2, 1);
  std::vector<float> pred = data.futures;
  // Piece 0 off by (3, 4) ft at every point, piece 1 exact: RMSE = sqrt(25 / 2) ft.
  for (int k = 0; k < kFuturePoints; ++k) {
    pred[FutureIndex(k, 0)] += 3;
    pred[FutureIndex(k, 1)] += 4;
  }
  const Rmse r = RmseOf(data, {0, 1}, pred.data());
  EXPECT_EQ(r.pieces, 2);
  for (double m : r.metres) EXPECT_NEAR(m, std::sqrt(12.5) * 0.3048, 1e-9);
}

TEST(EvaluationTest, PhasesFollowTheDocumentedBoundaries) {
  PieceInfo p;
  p.frame = 1000;
  p.lane_change_frame = 1051;
  EXPECT_EQ(PhaseOf(p), Phase::kBefore);
  p.lane_change_frame = 1050;
  EXPECT_EQ(PhaseOf(p), Phase::kDuring);
  p.lane_change_frame = 970;
  EXPECT_EQ(PhaseOf(p), Phase::kDuring);
  p.lane_change_frame = 969;
  EXPECT_EQ(PhaseOf(p), Phase::kAfter);
  p.lane_change_frame = -1;
  EXPECT_FALSE(PhaseOf(p).has_value());
}

}  // namespace
}  // namespace trajpred
