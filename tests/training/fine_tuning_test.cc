// Fine-tuning: training from given weights, frozen and slowed layer groups, and the epoch order
// of mixed training.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "model/core/predictor.h"
#include "model/training/evaluation.h"
#include "model/training/layer_groups.h"
#include "model/training/param_tensors.h"
#include "model/training/synthetic_dataset.h"
#include "model/training/trainer.h"

namespace trajpred {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

TrainOptions Options(Architecture arch, int epochs) {
  TrainOptions o;
  o.arch = arch;
  o.epochs = epochs;
  o.seed = 3;
  return o;
}

std::string GroupOf(const std::string& tensor) {
  return LayerGroupOfLayer(tensor.substr(0, tensor.find('.')));
}

// Per group: the Euclidean distance its tensors moved from `from` to `to`, and whether any of
// its values differs in its bits.
struct Moved {
  double distance = 0;
  bool changed = false;
};
std::map<std::string, Moved> MovedByGroup(const ModelParams<float>& from,
                                          const ModelParams<float>& to) {
  std::map<std::string, Moved> out;
  const auto a = ParamTensorsOf(from), b = ParamTensorsOf(to);
  for (size_t t = 0; t < a.size(); ++t) {
    Moved& m = out[GroupOf(a[t].name)];
    m.changed |= std::memcmp(a[t].data, b[t].data, sizeof(float) * a[t].size) != 0;
    for (Eigen::Index i = 0; i < a[t].size; ++i) {
      const double d = static_cast<double>(b[t].data[i]) - a[t].data[i];
      m.distance += d * d;
    }
  }
  for (auto& [group, m] : out) m.distance = std::sqrt(m.distance);
  return out;
}

TEST(LayerGroupsTest, EachArchitectureHasTheGroupsOfItsLayers) {
  EXPECT_THAT(LayerGroupsOf(Architecture::kCnnLstm),
              ElementsAre("encoder", "ego", "interaction", "decoder"));
  EXPECT_THAT(LayerGroupsOf(Architecture::kVanillaLstm), ElementsAre("encoder", "ego", "decoder"));
  EXPECT_THAT(LayerGroupsOf(Architecture::kInteractionOnly),
              ElementsAre("encoder", "interaction", "decoder"));
  EXPECT_TRUE(LayerGroupsOf(Architecture::kConstantVelocity).empty());
  // Every tensor of every architecture is in a group.
  for (Architecture arch : {Architecture::kCnnLstm, Architecture::kFcLstm,
                            Architecture::kInteractionOnly, Architecture::kVanillaLstm}) {
    const ModelParams<float> params = InitParams(arch, 1);
    for (const ParamTensor<const float>& t : ParamTensorsOf(params)) {
      EXPECT_FALSE(GroupOf(t.name).empty()) << t.name;
    }
  }
}

TEST(LayerGroupsTest, AGroupTheArchitectureLacksIsRefusedNamingItsGroups) {
  absl::StatusOr<std::vector<double>> s =
      TensorLrScales(Architecture::kVanillaLstm, {{"interaction", 0}});
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.status().message(), HasSubstr("encoder, ego, decoder"));
  EXPECT_FALSE(TensorLrScales(Architecture::kCnnLstm, {{"decoder", -1}}).ok());
  absl::StatusOr<TrainResult> r = [] {
    TrainOptions o = Options(Architecture::kVanillaLstm, 1);
    o.lr_scale = {{"interaction", 0.5}};
    return Train(SyntheticDataset(20, 1), o);
  }();
  EXPECT_FALSE(r.ok());
}

TEST(FineTuningTest, StartsFromTheInitialWeights) {
  const Dataset data = SyntheticDataset(40, 2);
  TrainOptions o = Options(Architecture::kCnnLstm, 1);
  o.init = InitParams(Architecture::kCnnLstm, 99);
  // Every group frozen: the weights are the initial ones, bit for bit.
  for (const std::string& g : LayerGroupsOf(o.arch)) o.lr_scale[g] = 0;
  absl::StatusOr<TrainResult> frozen = Train(data, o);
  ASSERT_TRUE(frozen.ok()) << frozen.status();
  for (const auto& [group, m] : MovedByGroup(*o.init, frozen->params)) {
    EXPECT_FALSE(m.changed) << group;
  }
  // Free, they move from there, not from the seed's initialisation.
  o.lr_scale.clear();
  absl::StatusOr<TrainResult> free = Train(data, o);
  ASSERT_TRUE(free.ok());
  absl::StatusOr<TrainResult> from_seed = Train(data, Options(Architecture::kCnnLstm, 1));
  ASSERT_TRUE(from_seed.ok());
  EXPECT_LT(MovedByGroup(*o.init, free->params)["decoder"].distance,
            MovedByGroup(*o.init, from_seed->params)["decoder"].distance);
  // Another architecture's weights are refused, naming both.
  o.init = InitParams(Architecture::kFcLstm, 1);
  absl::StatusOr<TrainResult> wrong = Train(data, o);
  ASSERT_FALSE(wrong.ok());
  EXPECT_THAT(wrong.status().message(), HasSubstr("fc_lstm"));
  EXPECT_THAT(wrong.status().message(), HasSubstr("cnn_lstm"));
}

// Zero epochs from an init: the init's weights, bit for bit, and the same predictions; without
// an init zero epochs are refused.
TEST(FineTuningTest, ZeroEpochsKeepTheInitAndEvaluateAsIt) {
  const Dataset data = SyntheticDataset(40, 2);
  TrainOptions o = Options(Architecture::kCnnLstm, 0);
  o.validation_fraction = 0.25;
  o.early_stopping = 2;
  absl::StatusOr<TrainResult> refused = Train(data, o);
  ASSERT_FALSE(refused.ok());
  EXPECT_THAT(refused.status().message(), HasSubstr("at least 1"));
  o.init = InitParams(Architecture::kCnnLstm, 7);
  absl::StatusOr<TrainResult> kept = Train(data, o);
  ASSERT_TRUE(kept.ok()) << kept.status();
  EXPECT_TRUE(kept->history.empty());
  EXPECT_EQ(kept->best_epoch, 0);
  for (const auto& [group, m] : MovedByGroup(*o.init, kept->params)) {
    EXPECT_FALSE(m.changed) << group;
  }
  const absl::StatusOr<Evaluation> a = Evaluate(*MakePredictor(*o.init), data, Split::kTest);
  const absl::StatusOr<Evaluation> b = Evaluate(*MakePredictor(kept->params), data, Split::kTest);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->all.metres, b->all.metres);
}

// Trained relative to constant velocity: the weights carry the base, the fitted targets are the
// futures minus the extrapolation (on futures that are exactly the extrapolation, the network is
// pushed towards zero outputs), and an init of the other base is refused.
TEST(FineTuningTest, AConstantVelocityBaseIsCarriedAndFitsTheResidual) {
  Dataset data = SyntheticDataset(48, 5);
  std::vector<float> cv(data.futures.size());
  ASSERT_TRUE(MakeConstantVelocityPredictor()->Predict(data.scenes, absl::MakeSpan(cv)).ok());
  data.futures = cv;
  TrainOptions o = Options(Architecture::kVanillaLstm, 20);
  o.lr = 3e-3;
  o.output_base = OutputBase::kConstantVelocity;
  absl::StatusOr<TrainResult> r = Train(data, o);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->params.base, OutputBase::kConstantVelocity);
  // The network alone (base origin) should now answer close to zero, and the served predictor
  // close to the extrapolation; from its initialisation it was far from both.
  ModelParams<float> network = r->params;
  network.base = OutputBase::kOrigin;
  auto rms = [&](const Predictor& p, const std::vector<float>& target) {
    std::vector<float> out(data.futures.size());
    EXPECT_TRUE(p.Predict(data.scenes, absl::MakeSpan(out)).ok());
    double s = 0;
    for (size_t i = 0; i < out.size(); ++i) s += (out[i] - target[i]) * (out[i] - target[i]);
    return std::sqrt(s / static_cast<double>(out.size()));
  };
  const std::vector<float> zeros(data.futures.size(), 0.0f);
  ModelParams<float> init = InitParams(o.arch, o.seed);
  EXPECT_LT(rms(*MakePredictor(network), zeros), 0.5 * rms(*MakePredictor(init), zeros));
  EXPECT_LT(rms(*MakePredictor(r->params), cv), 0.5 * rms(*MakePredictor(init), zeros));
  o.init = InitParams(o.arch, 2);  // base origin
  absl::StatusOr<TrainResult> refused = Train(data, o);
  ASSERT_FALSE(refused.ok());
  EXPECT_THAT(refused.status().message(), HasSubstr("relative to origin"));
}

TEST(FineTuningTest, AFrozenGroupStaysBitIdenticalAndTheOthersTrain) {
  const Dataset data = SyntheticDataset(48, 4);
  TrainOptions o = Options(Architecture::kCnnLstm, 2);
  o.init = InitParams(Architecture::kCnnLstm, 7);
  o.lr_scale = {{"encoder", 0}, {"interaction", 0}};
  o.weight_decay = 0.01;  // a frozen tensor is not decayed either
  absl::StatusOr<TrainResult> r = Train(data, o);
  ASSERT_TRUE(r.ok()) << r.status();
  std::map<std::string, Moved> moved = MovedByGroup(*o.init, r->params);
  EXPECT_FALSE(moved["encoder"].changed);
  EXPECT_FALSE(moved["interaction"].changed);
  EXPECT_TRUE(moved["ego"].changed);
  EXPECT_TRUE(moved["decoder"].changed);
}

TEST(FineTuningTest, AScaledGroupMovesLess) {
  const Dataset data = SyntheticDataset(48, 5);
  TrainOptions o = Options(Architecture::kVanillaLstm, 1);
  o.init = InitParams(Architecture::kVanillaLstm, 8);
  absl::StatusOr<TrainResult> full = Train(data, o);
  o.lr_scale = {{"decoder", 0.1}};
  absl::StatusOr<TrainResult> slowed = Train(data, o);
  ASSERT_TRUE(full.ok() && slowed.ok());
  const double full_move = MovedByGroup(*o.init, full->params)["decoder"].distance;
  const double slow_move = MovedByGroup(*o.init, slowed->params)["decoder"].distance;
  EXPECT_GT(slow_move, 0);
  // Adam's steps are about lr each whatever the gradient's scale, so a tenth of the rate moves
  // the group by about a tenth; half is a wide margin.
  EXPECT_LT(slow_move, 0.5 * full_move);
  // A factor of 1 is the unscaled run, bit for bit.
  o.lr_scale = {{"decoder", 1}};
  absl::StatusOr<TrainResult> one = Train(data, o);
  ASSERT_TRUE(one.ok());
  EXPECT_FALSE(MovedByGroup(full->params, one->params)["decoder"].changed);
  EXPECT_FALSE(MovedByGroup(full->params, one->params)["encoder"].changed);
}

TEST(MixedEpochOrderTest, DrawsEachInputInProportionOnceBeforeTwice) {
  // Input 0: 10 pieces, input 1: 30 pieces, input 2: 5 pieces of weight 0.
  std::vector<uint32_t> input_of;
  for (int i = 0; i < 10; ++i) input_of.push_back(0);
  for (int i = 0; i < 30; ++i) input_of.push_back(1);
  for (int i = 0; i < 5; ++i) input_of.push_back(2);
  const std::vector<double> weights = {3, 1, 0};
  const std::vector<size_t> order = MixedEpochOrder(input_of, weights, 5, 2);
  ASSERT_EQ(order.size(), input_of.size());
  std::vector<int> per_input(3, 0);
  std::map<size_t, int> times;
  for (size_t i : order) {
    ++per_input[input_of[i]];
    ++times[i];
  }
  // 45 positions: 3/4 → 33.75 → 34, 1/4 → 11.25 → 11, none for weight 0.
  EXPECT_THAT(per_input, ElementsAre(34, 11, 0));
  // Input 0's 34 draws go over its 10 pieces three times and then 4 of them.
  for (size_t i = 0; i < 10; ++i) EXPECT_TRUE(times[i] == 3 || times[i] == 4) << i;
  for (size_t i = 10; i < 40; ++i) EXPECT_LE(times[i], 1) << i;
  EXPECT_EQ(order, MixedEpochOrder(input_of, weights, 5, 2));
  EXPECT_NE(order, MixedEpochOrder(input_of, weights, 5, 3)) << "each epoch its own order";
}

TEST(MixedEpochOrderTest, TrainingRejectsAWeightedInputWithoutTrainingPieces) {
  const Dataset data = SyntheticDataset(20, 1, 0.5);  // pieces 10…19 are test pieces
  TrainOptions o = Options(Architecture::kVanillaLstm, 1);
  o.mix_weights = {1, 1};
  o.mix_input.assign(20, 0);
  std::fill(o.mix_input.begin() + 10, o.mix_input.end(), 1);
  absl::StatusOr<TrainResult> r = Train(data, o);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), HasSubstr("mix input 2"));
  o.mix_weights = {1, 0};
  EXPECT_TRUE(Train(data, o).ok());
}

}  // namespace
}  // namespace trajpred
