// The trainer: its forward pass is the served one, runs are bit-for-bit reproducible and
// resumable, training learns, and the evaluation computes the paper's metric.
#include "model/training/trainer.h"

#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"
#include "model/core/predictor.h"
#include "model/training/evaluation.h"
#include "model/training/model_gradients.h"
#include "model/training/param_tensors.h"
#include "model/training/synthetic_dataset.h"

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
