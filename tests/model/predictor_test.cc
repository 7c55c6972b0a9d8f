#include "model/core/predictor.h"

#include <cmath>
#include <thread>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "model/core/model_params.h"
#include "tests/model/test_util.h"

namespace trajpred {
namespace {

using ::testing::HasSubstr;
using ::trajpred::testing::FillEmptySlots;
using ::trajpred::testing::RandomMasks;
using ::trajpred::testing::RandomScenes;

// docs/MODEL.md written out literally for one scene, in double, without the core's batching:
// an empty slot's encoding is zero and its history is not looked at.
std::vector<double> NaiveForward(const ModelParams<float>& pf, const float* scene,
                                 SlotMask mask = kAllSlots) {
  const ArchitectureTraits traits = TraitsOf(pf.arch);
  using M = Eigen::MatrixXd;
  using V = Eigen::VectorXd;
  auto leaky = [](V v) { return V(v.array().max(0.1 * v.array())); };
  auto linear = [](const LinearParams<float>& p, const V& x) {
    return V(p.weight.cast<double>() * x + p.bias.cast<double>());
  };
  auto sigmoid = [](const V& v) { return V(1.0 / (1.0 + (-v.array()).exp())); };
  auto lstm_step = [&](const LstmParams<float>& p, const V& x, V& h, V& c) {
    const int hid = p.hidden();
    V g = p.w_ih.cast<double>() * x + p.b_ih.cast<double>() + p.b_hh.cast<double>() +
          p.w_hh.cast<double>() * h;
    V i = sigmoid(g.segment(0, hid)), f = sigmoid(g.segment(hid, hid));
    V gg = g.segment(2 * hid, hid).array().tanh(), o = sigmoid(g.segment(3 * hid, hid));
    c = f.cwiseProduct(c) + i.cwiseProduct(gg);
    h = o.cwiseProduct(V(c.array().tanh()));
  };
  std::vector<V> enc(kSlots, V::Zero(kEncoderHidden));
  for (int slot = 0; slot < kSlots; ++slot) {
    if (!traits.encodes_all_slots && slot != kEgoSlot) continue;
    if (!SlotPresent(mask, slot)) continue;
    V h = V::Zero(kEncoderHidden), c = V::Zero(kEncoderHidden);
    for (int t = 0; t < kHistoryPoints; ++t) {
      V x(2);
      x << scene[SceneIndex(slot, t, 0)], scene[SceneIndex(slot, t, 1)];
      lstm_step(pf.enc, leaky(linear(pf.emb, x)), h, c);
    }
    enc[slot] = h;
  }
  V z(traits.decoder_input);
  int row = 0;
  if (traits.has_cnn || traits.has_fc_interaction) {
    V hidden;
    if (traits.has_cnn) {
      // conv1 on the 3×3 grid: output (r, c) sums the 2×2 cells below and right of it.
      const M w1 = pf.conv1.weight.cast<double>();  // packed: (kh, kw, in)
      V conv1_out(4 * kConv1Channels);
      for (int r = 0; r < 2; ++r) {
        for (int cc = 0; cc < 2; ++cc) {
          V acc = pf.conv1.bias.cast<double>();
          for (int kh = 0; kh < 2; ++kh) {
            for (int kw = 0; kw < 2; ++kw) {
              const int k = kh * 2 + kw;
              acc += w1.middleCols(k * kEncoderHidden, kEncoderHidden) *
                     leaky(enc[(r + kh) * 3 + cc + kw]);
            }
          }
          conv1_out.segment((r * 2 + cc) * kConv1Channels, kConv1Channels) = leaky(acc);
        }
      }
      hidden = leaky(linear(pf.conv2, conv1_out));
    } else {
      V flat(kSlots * kEncoderHidden);
      for (int slot = 0; slot < kSlots; ++slot) {
        flat.segment(slot * kEncoderHidden, kEncoderHidden) = leaky(enc[slot]);
      }
      hidden = leaky(linear(pf.fc_i, flat));
    }
    z.segment(0, kInteractionFeatures) = leaky(linear(pf.fc_n, hidden));
    row = kInteractionFeatures;
  }
  if (traits.has_ego_channel) z.segment(row, kEgoFeatures) = leaky(linear(pf.fc_e, enc[kEgoSlot]));
  std::vector<double> future;
  V h = V::Zero(kDecoderHidden), c = V::Zero(kDecoderHidden);
  for (int t = 0; t < kFuturePoints; ++t) {
    lstm_step(pf.dec, z, h, c);
    V point = linear(pf.out, h);
    future.push_back(point(0));
    future.push_back(point(1));
  }
  return future;
}

class NeuralPredictorTest : public ::testing::TestWithParam<Architecture> {};

TEST_P(NeuralPredictorTest, MatchesLiteralForwardPass) {
  const ModelParams<float> params = InitParams(GetParam(), 7);
  std::unique_ptr<Predictor> predictor = MakePredictor(params);
  ASSERT_EQ(predictor->architecture(), GetParam());
  const int n = 5;
  const std::vector<float> scenes = RandomScenes(n, 11);
  std::vector<float> futures(n * kFutureFloats);
  ASSERT_TRUE(predictor->Predict(scenes, absl::MakeSpan(futures)).ok());
  for (int s = 0; s < n; ++s) {
    const std::vector<double> expected = NaiveForward(params, scenes.data() + s * kSceneFloats);
    for (size_t i = 0; i < kFutureFloats; ++i) {
      EXPECT_NEAR(futures[s * kFutureFloats + i], expected[i], 1e-4 + 1e-5 * std::abs(expected[i]))
          << "scene " << s << " value " << i;
    }
  }
}

// Both forward paths, the packed kernels of the selected instruction set and the layer code.
std::vector<std::unique_ptr<Predictor>> BothPaths(const ModelParams<float>& params) {
  std::vector<std::unique_ptr<Predictor>> paths;
  paths.push_back(MakePredictor(params));
  paths.push_back(MakeLayerPredictor(params));
  return paths;
}

TEST_P(NeuralPredictorTest, MatchesLiteralForwardPassWithEmptySlots) {
  const ModelParams<float> params = InitParams(GetParam(), 7);
  const int n = 27;  // every count of empty neighbours three times
  const std::vector<SlotMask> masks = RandomMasks(n, 3);
  std::vector<float> scenes = RandomScenes(n, 11);
  const std::vector<float> clean = scenes;
  FillEmptySlots(scenes, masks, std::nanf(""));
  for (const std::unique_ptr<Predictor>& predictor : BothPaths(params)) {
    std::vector<float> futures(n * kFutureFloats);
    ASSERT_TRUE(predictor->Predict(scenes, masks, absl::MakeSpan(futures)).ok());
    for (int s = 0; s < n; ++s) {
      const std::vector<double> expected =
          NaiveForward(params, clean.data() + s * kSceneFloats, masks[s]);
      for (size_t i = 0; i < kFutureFloats; ++i) {
        ASSERT_NEAR(futures[s * kFutureFloats + i], expected[i],
                    1e-4 + 1e-5 * std::abs(expected[i]))
            << "scene " << s << " (mask " << masks[s] << ") value " << i;
      }
    }
  }
}

TEST_P(NeuralPredictorTest, AllSlotsMasksChangeNoBit) {
  const ModelParams<float> params = InitParams(GetParam(), 4);
  for (int n : {1, 70}) {
    const std::vector<float> scenes = RandomScenes(n, 21);
    const std::vector<SlotMask> full(n, kAllSlots);
    for (const std::unique_ptr<Predictor>& predictor : BothPaths(params)) {
      std::vector<float> without(n * kFutureFloats), with(n * kFutureFloats);
      ASSERT_TRUE(predictor->Predict(scenes, absl::MakeSpan(without)).ok());
      ASSERT_TRUE(predictor->Predict(scenes, full, absl::MakeSpan(with)).ok());
      EXPECT_EQ(without, with) << n << " scenes";
    }
  }
}

TEST_P(NeuralPredictorTest, MaskedBatchEqualsSingleScenesAcrossChunks) {
  const int n = 150;
  const std::vector<float> scenes = RandomScenes(n, 6);
  const std::vector<SlotMask> masks = RandomMasks(n, 8);
  for (const std::unique_ptr<Predictor>& predictor : BothPaths(InitParams(GetParam(), 3))) {
    std::vector<float> batch(n * kFutureFloats);
    ASSERT_TRUE(predictor->Predict(scenes, masks, absl::MakeSpan(batch)).ok());
    for (int s = 0; s < n; ++s) {
      std::vector<float> single(kFutureFloats);
      ASSERT_TRUE(predictor
                      ->Predict(absl::MakeConstSpan(scenes.data() + s * kSceneFloats, kSceneFloats),
                                absl::MakeConstSpan(&masks[s], 1), absl::MakeSpan(single))
                      .ok());
      for (size_t i = 0; i < kFutureFloats; ++i) {
        ASSERT_NEAR(batch[s * kFutureFloats + i], single[i], 1e-4 + 1e-5 * std::abs(single[i]))
            << "scene " << s;
      }
    }
  }
}

TEST_P(NeuralPredictorTest, BatchEqualsSingleScenesAcrossChunks) {
  std::unique_ptr<Predictor> predictor = MakePredictor(InitParams(GetParam(), 3));
  const int n = 150;  // more than one chunk, and a partial last chunk
  const std::vector<float> scenes = RandomScenes(n, 5);
  std::vector<float> batch(n * kFutureFloats);
  ASSERT_TRUE(predictor->Predict(scenes, absl::MakeSpan(batch)).ok());
  for (int s = 0; s < n; ++s) {
    std::vector<float> single(kFutureFloats);
    ASSERT_TRUE(predictor
                    ->Predict(absl::MakeConstSpan(scenes.data() + s * kSceneFloats, kSceneFloats),
                              absl::MakeSpan(single))
                    .ok());
    for (size_t i = 0; i < kFutureFloats; ++i) {
      EXPECT_NEAR(batch[s * kFutureFloats + i], single[i], 1e-4 + 1e-5 * std::abs(single[i]));
    }
  }
}

TEST_P(NeuralPredictorTest, ConcurrentCallsAgreeWithSerialOnes) {
  std::shared_ptr<const Predictor> predictor = MakePredictor(InitParams(GetParam(), 9));
  const int n = 70;
  const std::vector<float> scenes = RandomScenes(n, 13);
  std::vector<float> serial(n * kFutureFloats);
  ASSERT_TRUE(predictor->Predict(scenes, absl::MakeSpan(serial)).ok());
  std::vector<std::vector<float>> results(4, std::vector<float>(n * kFutureFloats));
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      for (int repeat = 0; repeat < 3; ++repeat) {
        // Alternate batch and single calls so that per-thread scratch space changes size.
        if ((repeat + t) % 2 == 0) {
          (void)predictor->Predict(scenes, absl::MakeSpan(results[t]));
        } else {
          for (int s = 0; s < n; ++s) {
            (void)predictor->Predict(
                absl::MakeConstSpan(scenes.data() + s * kSceneFloats, kSceneFloats),
                absl::MakeSpan(results[t].data() + s * kFutureFloats, kFutureFloats));
          }
        }
      }
    });
  }
  for (std::thread& t : threads) t.join();
  for (int t = 0; t < 4; ++t) {
    for (size_t i = 0; i < serial.size(); ++i) {
      EXPECT_NEAR(results[t][i], serial[i], 1e-4 + 1e-5 * std::abs(serial[i]));
    }
  }
}

INSTANTIATE_TEST_SUITE_P(AllNeural, NeuralPredictorTest,
                         ::testing::Values(Architecture::kCnnLstm, Architecture::kFcLstm,
                                           Architecture::kInteractionOnly,
                                           Architecture::kVanillaLstm),
                         [](const auto& info) {
                           return std::string(ArchitectureName(info.param));
                         });

TEST(PredictorTest, VanillaLstmIgnoresNeighboursAndCnnLstmDoesNot) {
  std::vector<float> scenes = RandomScenes(2, 17);
  // Scene 1: same ego, neighbours moved.
  std::copy_n(scenes.begin(), kSceneFloats, scenes.begin() + kSceneFloats);
  for (int slot = 0; slot < kSlots; ++slot) {
    if (slot == kEgoSlot) continue;
    for (int t = 0; t < kHistoryPoints; ++t) scenes[kSceneFloats + SceneIndex(slot, t, 1)] += 25.0f;
  }
  std::vector<float> out(2 * kFutureFloats);
  ASSERT_TRUE(MakePredictor(InitParams(Architecture::kVanillaLstm, 1))
                  ->Predict(scenes, absl::MakeSpan(out))
                  .ok());
  for (size_t i = 0; i < kFutureFloats; ++i) EXPECT_EQ(out[i], out[kFutureFloats + i]);
  ASSERT_TRUE(MakePredictor(InitParams(Architecture::kCnnLstm, 1))
                  ->Predict(scenes, absl::MakeSpan(out))
                  .ok());
  double difference = 0;
  for (size_t i = 0; i < kFutureFloats; ++i)
    difference += std::abs(out[i] - out[kFutureFloats + i]);
  EXPECT_GT(difference, 1e-4);
}

// Models that read only the ego give the same futures whatever the masks say; the interaction
// models' futures change when a neighbour is empty.
TEST(PredictorTest, EmptySlotsChangeOnlyTheModelsThatReadNeighbours) {
  const int n = 18;
  const std::vector<float> scenes = RandomScenes(n, 19);
  const std::vector<SlotMask> masks = RandomMasks(n, 2);
  for (Architecture arch : AllArchitectures()) {
    SCOPED_TRACE(ArchitectureName(arch));
    for (const std::unique_ptr<Predictor>& predictor : BothPaths(InitParams(arch, 1))) {
      std::vector<float> complete(n * kFutureFloats), masked(n * kFutureFloats);
      ASSERT_TRUE(predictor->Predict(scenes, absl::MakeSpan(complete)).ok());
      ASSERT_TRUE(predictor->Predict(scenes, masks, absl::MakeSpan(masked)).ok());
      for (int s = 0; s < n; ++s) {
        double difference = 0;
        for (size_t i = 0; i < kFutureFloats; ++i) {
          difference += std::abs(complete[s * kFutureFloats + i] - masked[s * kFutureFloats + i]);
        }
        if (!TraitsOf(arch).encodes_all_slots) {
          EXPECT_EQ(difference, 0) << "scene " << s;
        } else if (masks[s] == kAllSlots) {  // the same, but batched with other scenes
          EXPECT_LT(difference, 1e-5) << "scene " << s;
        } else {
          EXPECT_GT(difference, 1e-4) << "scene " << s;
        }
      }
    }
  }
}

TEST(PredictorTest, RejectsMasksWithoutTheEgoOrOfTheWrongCount) {
  const std::vector<float> scenes = RandomScenes(3, 1);
  std::vector<float> futures(3 * kFutureFloats);
  for (Architecture arch : AllArchitectures()) {
    SCOPED_TRACE(ArchitectureName(arch));
    for (const std::unique_ptr<Predictor>& predictor : BothPaths(InitParams(arch, 1))) {
      const SlotMask no_ego = kAllSlots & ~SlotBit(kEgoSlot);
      absl::Status s = predictor->Predict(
          scenes, std::vector<SlotMask>{kAllSlots, no_ego, kAllSlots}, absl::MakeSpan(futures));
      EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
      EXPECT_THAT(s.message(), HasSubstr("scene 1: slot 5 (ego) is empty"));
      s = predictor->Predict(scenes, std::vector<SlotMask>{kAllSlots, kAllSlots, 0x3ff},
                             absl::MakeSpan(futures));
      EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
      EXPECT_THAT(s.message(), HasSubstr("scene 2: slot mask 0x3ff has bits beyond slot 9"));
      s = predictor->Predict(scenes, std::vector<SlotMask>{kAllSlots, kAllSlots},
                             absl::MakeSpan(futures));
      EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
      EXPECT_THAT(s.message(), HasSubstr("2 slot masks for 3 scenes"));
    }
  }
}

TEST(PredictorTest, ConstantVelocityHoldsTheLastStep) {
  std::vector<float> scene(kSceneFloats, 0.0f);
  for (int t = 0; t < kHistoryPoints; ++t) {
    scene[SceneIndex(kEgoSlot, t, 0)] = 0.1f * static_cast<float>(t - 15);   // 0.5 ft/s lateral
    scene[SceneIndex(kEgoSlot, t, 1)] = 12.0f * static_cast<float>(t - 15);  // 60 ft/s
  }
  std::vector<float> future(kFutureFloats);
  std::unique_ptr<Predictor> cv = MakePredictor(InitParams(Architecture::kConstantVelocity, 0));
  EXPECT_EQ(cv->architecture(), Architecture::kConstantVelocity);
  ASSERT_TRUE(cv->Predict(scene, absl::MakeSpan(future)).ok());
  for (int k = 0; k < kFuturePoints; ++k) {
    EXPECT_NEAR(future[FutureIndex(k, 0)], 0.25f * (k + 1), 1e-5);
    EXPECT_NEAR(future[FutureIndex(k, 1)], 30.0f * (k + 1), 1e-4);
  }
}

// Outputs relative to constant velocity: every predictor of the weights (packed kernels, the
// layer code, bf16 where the CPU has it) answers the network's outputs plus the extrapolation.
TEST(PredictorTest, AConstantVelocityBaseAddsTheExtrapolationToTheOutputs) {
  const std::vector<float> scenes = RandomScenes(5, 4);
  const std::vector<SlotMask> masks = RandomMasks(5, 6);
  std::vector<float> cv(5 * kFutureFloats);
  ASSERT_TRUE(MakeConstantVelocityPredictor()->Predict(scenes, absl::MakeSpan(cv)).ok());
  for (Architecture arch : {Architecture::kCnnLstm, Architecture::kVanillaLstm}) {
    ModelParams<float> origin = InitParams(arch, 8);
    ModelParams<float> based = origin;
    based.base = OutputBase::kConstantVelocity;
    std::vector<std::unique_ptr<Predictor>> plain, shifted;
    plain.push_back(MakePredictor(origin));
    shifted.push_back(MakePredictor(based));
    plain.push_back(MakeLayerPredictor(origin));
    shifted.push_back(MakeLayerPredictor(based));
    if (PrecisionSupported(Precision::kBf16)) {
      plain.push_back(*MakePredictorIn(origin, Precision::kBf16));
      shifted.push_back(*MakePredictorIn(based, Precision::kBf16));
    }
    for (size_t p = 0; p < plain.size(); ++p) {
      std::vector<float> a(5 * kFutureFloats), b(5 * kFutureFloats);
      ASSERT_TRUE(plain[p]->Predict(scenes, masks, absl::MakeSpan(a)).ok());
      ASSERT_TRUE(shifted[p]->Predict(scenes, masks, absl::MakeSpan(b)).ok());
      for (size_t i = 0; i < a.size(); ++i) {
        EXPECT_FLOAT_EQ(b[i], a[i] + cv[i]) << ArchitectureName(arch) << " predictor " << p;
      }
    }
  }
  // The shift the trainer subtracts is the one served.
  std::vector<float> zero(5 * kFutureFloats, 0.0f);
  ShiftByConstantVelocity(scenes.data(), 5, 1, zero.data());
  EXPECT_EQ(zero, cv);
  ShiftByConstantVelocity(scenes.data(), 5, -1, zero.data());
  EXPECT_EQ(zero, std::vector<float>(5 * kFutureFloats, 0.0f));
  EXPECT_EQ(*ParseOutputBase("constant_velocity"), OutputBase::kConstantVelocity);
  EXPECT_EQ(OutputBaseName(OutputBase::kOrigin), "origin");
  EXPECT_THAT(ParseOutputBase("cv").status().message(), HasSubstr("origin nor constant_velocity"));
}

TEST(PredictorTest, RejectsMismatchedSizes) {
  std::unique_ptr<Predictor> predictor = MakePredictor(InitParams(Architecture::kCnnLstm, 1));
  std::vector<float> scenes(kSceneFloats * 2), futures(kFutureFloats);
  absl::Status s = predictor->Predict(scenes, absl::MakeSpan(futures));
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("expected 40"));
  scenes.resize(kSceneFloats + 1);
  s = predictor->Predict(scenes, absl::MakeSpan(futures));
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("not a multiple of 288"));
}

TEST(PredictorTest, EmptyBatchIsFine) {
  std::unique_ptr<Predictor> predictor = MakePredictor(InitParams(Architecture::kFcLstm, 1));
  EXPECT_TRUE(predictor->Predict({}, {}).ok());
}

TEST(PredictorTest, NonFiniteInputGivesNonFiniteOutputNotACrash) {
  std::vector<float> scene = RandomScenes(1, 2);
  scene[SceneIndex(3, 7, 1)] = std::nanf("");
  std::vector<float> future(kFutureFloats);
  ASSERT_TRUE(MakePredictor(InitParams(Architecture::kCnnLstm, 1))
                  ->Predict(scene, absl::MakeSpan(future))
                  .ok());
  EXPECT_TRUE(std::isnan(future[0]));
}

TEST(ArchitectureTest, NamesRoundTripAndUnknownIsNamed) {
  for (Architecture arch : AllArchitectures()) {
    absl::StatusOr<Architecture> parsed = ParseArchitecture(ArchitectureName(arch));
    ASSERT_TRUE(parsed.ok());
    EXPECT_EQ(*parsed, arch);
  }
  absl::StatusOr<Architecture> bad = ParseArchitecture("cnn-lstm");
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(bad.status().message(), HasSubstr("'cnn-lstm'"));
}

TEST(ArchitectureTest, ParameterCountsMatchThePyTorchModules) {
  // Counted from tests/reference/trajpred_ref.py's modules (sum of p.numel()).
  auto count = [](Architecture arch) {
    int64_t total = 0;
    for (const TensorSpec& spec : ExpectedTensors(arch)) {
      int64_t n = 1;
      for (int64_t d : spec.shape) n *= d;
      total += n;
    }
    return total;
  };
  EXPECT_EQ(count(Architecture::kVanillaLstm), 32722);
  EXPECT_EQ(count(Architecture::kFcLstm), 94354);
  EXPECT_EQ(count(Architecture::kInteractionOnly), 89266);
  EXPECT_EQ(count(Architecture::kCnnLstm), 98514);
  EXPECT_EQ(count(Architecture::kConstantVelocity), 0);
}

}  // namespace
}  // namespace trajpred
