// Finite-difference checks, in double, of every layer's backward pass and of the whole training
// backward pass of each architecture, with every slot present and with empty slots.
#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "model/core/model_params.h"
#include "model/layers/conv2x2.h"
#include "model/layers/leaky_relu.h"
#include "model/layers/linear.h"
#include "model/layers/lstm.h"
#include "model/training/model_gradients.h"
#include "model/training/param_tensors.h"
#include "model/training/synthetic_dataset.h"

namespace trajpred {
namespace {

using Mat = MatrixT<double>;
using Vec = VectorT<double>;

Mat Random(int rows, int cols, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Mat m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = u(rng);
  return m;
}

// Central difference of f with respect to each element of `values` against `analytic`, at
// most max_checks elements spread over the tensor. The step trades truncation error (∝ step²)
// against rounding (∝ ε·|f|/step): the whole-model losses are ~1e4 (feet², weighted), so
// they need a larger step than the unit-scale layer checks.
void ExpectGradient(const std::string& what, double* values, Eigen::Index size,
                    const double* analytic, const std::function<double()>& f,
                    Eigen::Index max_checks = 1 << 30, double step = 1e-6) {
  // Rounding in f's value is a few ε·|f|; divided by 2·step it bounds the absolute error.
  const double rounding = 50 * std::numeric_limits<double>::epsilon() * std::abs(f()) / step;
  const Eigen::Index stride = std::max<Eigen::Index>(1, size / max_checks);
  int checked = 0;
  for (Eigen::Index i = 0; i < size; i += stride, ++checked) {
    const double saved = values[i];
    values[i] = saved + step;
    const double up = f();
    values[i] = saved - step;
    const double down = f();
    values[i] = saved;
    const double numeric = (up - down) / (2 * step);
    EXPECT_NEAR(analytic[i], numeric, 1e-7 + rounding + 1e-5 * std::abs(numeric))
        << what << "[" << i << "]";
  }
  EXPECT_GT(checked, 0) << what;
}

TEST(LayerGradientTest, Linear) {
  std::mt19937_64 rng(1);
  LinearParams<double> p{Random(5, 4, rng), Random(5, 1, rng)};
  Mat x = Random(4, 3, rng), r = Random(5, 3, rng);
  auto loss = [&] {
    Mat y(5, 3);
    LinearForward<double>(p, x, y);
    return (y.array() * r.array()).sum();
  };
  LinearParams<double> g{Mat::Zero(5, 4), Vec::Zero(5)};
  Mat dx(4, 3);
  LinearBackward<double>(p, x, r, g, dx);
  ExpectGradient("weight", p.weight.data(), p.weight.size(), g.weight.data(), loss);
  ExpectGradient("bias", p.bias.data(), p.bias.size(), g.bias.data(), loss);
  ExpectGradient("x", x.data(), x.size(), dx.data(), loss);
}

TEST(LayerGradientTest, LeakyRelu) {
  std::mt19937_64 rng(2);
  Mat x = Random(6, 4, rng), r = Random(6, 4, rng);
  auto loss = [&] {
    Mat y = x;
    LeakyReluInPlace<double>(y, 0.1);
    return (y.array() * r.array()).sum();
  };
  Mat y = x;
  LeakyReluInPlace<double>(y, 0.1);
  Mat dx = r;
  LeakyReluBackwardInPlace<double>(y, dx, 0.1);
  ExpectGradient("x", x.data(), x.size(), dx.data(), loss);
}

TEST(LayerGradientTest, LstmThroughTime) {
  std::mt19937_64 rng(3);
  const int in = 3, hid = 4, n = 2, steps = 4;
  LstmParams<double> p{Random(4 * hid, in, rng), Random(4 * hid, hid, rng), Random(4 * hid, 1, rng),
                       Random(4 * hid, 1, rng)};
  Mat x = Random(in, steps * n, rng);  // columns (step, sample)
  Mat rh = Random(hid, steps * n, rng), rc = Random(hid, n, rng);
  Mat gates(4 * hid, steps * n), c(hid, steps * n), h(hid, steps * n);
  auto forward = [&] {
    Mat gin(4 * hid, steps * n);
    LstmInputProjection<double>(p, x, gin);
    for (int t = 0; t < steps; ++t) {
      const int prev = (t == 0 ? 0 : t - 1) * n;
      LstmStep<double>(p, gin.middleCols(t * n, n), h.middleCols(prev, n), c.middleCols(prev, n),
                       t == 0, gates.middleCols(t * n, n), c.middleCols(t * n, n),
                       h.middleCols(t * n, n));
    }
    // Every h is an output, and so is the last c.
    return (h.array() * rh.array()).sum() + (c.rightCols(n).array() * rc.array()).sum();
  };
  forward();
  LstmParams<double> g{Mat::Zero(4 * hid, in), Mat::Zero(4 * hid, hid), Vec::Zero(4 * hid),
                       Vec::Zero(4 * hid)};
  Mat dgin(4 * hid, steps * n), dh(hid, n), dh_prev = Mat::Zero(hid, n), dc = rc;
  for (int t = steps - 1; t >= 0; --t) {
    const int prev = (t == 0 ? 0 : t - 1) * n;
    dh = rh.middleCols(t * n, n);
    if (t < steps - 1) dh += dh_prev;
    LstmStepBackward<double>(p, gates.middleCols(t * n, n), h.middleCols(prev, n),
                             c.middleCols(prev, n), c.middleCols(t * n, n), t == 0, dh, dc,
                             dgin.middleCols(t * n, n), dh_prev, g);
  }
  Mat dx(in, steps * n);
  LstmInputProjectionBackward<double>(p, x, dgin, g, dx);
  ExpectGradient("w_ih", p.w_ih.data(), p.w_ih.size(), g.w_ih.data(), forward);
  ExpectGradient("w_hh", p.w_hh.data(), p.w_hh.size(), g.w_hh.data(), forward);
  ExpectGradient("b_ih", p.b_ih.data(), p.b_ih.size(), g.b_ih.data(), forward);
  ExpectGradient("b_hh", p.b_hh.data(), p.b_hh.size(), g.b_hh.data(), forward);
  ExpectGradient("x", x.data(), x.size(), dx.data(), forward);
  EXPECT_TRUE(dc.isZero()) << "no state before the first step";
}

TEST(LayerGradientTest, Conv2x2OnThreeByThreeGrid) {
  std::mt19937_64 rng(4);
  const int in = 3, out = 5, n = 2;
  Conv2x2Params<double> p{Random(out, 4 * in, rng), Random(out, 1, rng)};
  Mat grid = Random(in, 9 * n, rng), r = Random(out, 4 * n, rng);
  auto loss = [&] {
    Mat patches(4 * in, 4 * n), y(out, 4 * n);
    Conv2x2Im2Col<double>(grid, 3, 3, patches);
    LinearForward<double>(p, patches, y);
    return (y.array() * r.array()).sum();
  };
  Mat patches(4 * in, 4 * n);
  Conv2x2Im2Col<double>(grid, 3, 3, patches);
  Conv2x2Params<double> g{Mat::Zero(out, 4 * in), Vec::Zero(out)};
  Mat dpatches(4 * in, 4 * n);
  LinearBackward<double>(p, patches, r, g, dpatches);
  Mat dgrid = Mat::Zero(in, 9 * n);
  Conv2x2Col2ImAdd<double>(dpatches, 3, 3, dgrid);
  ExpectGradient("kernel", p.weight.data(), p.weight.size(), g.weight.data(), loss);
  ExpectGradient("bias", p.bias.data(), p.bias.size(), g.bias.data(), loss);
  ExpectGradient("grid", grid.data(), grid.size(), dgrid.data(), loss);
}

class ArchitectureGradientTest : public ::testing::TestWithParam<Architecture> {};

// Finite differences of the whole model's loss on three scenes with the given slot masks (null:
// every slot present).
void ExpectModelGradients(Architecture arch, const float* scenes, const SlotMask* masks,
                          const float* futures) {
  ModelParams<double> p = CastParams<double>(InitParams(arch, 11));
  TrainingWorkspace<double> ws;
  ModelParams<double> grads;
  LossAndGradients<double>(p, scenes, masks, futures, 3, ws, &grads);
  auto loss = [&] { return LossAndGradients<double>(p, scenes, masks, futures, 3, ws, nullptr); };
  std::vector<ParamTensor<double>> values = ParamTensorsOf(p);
  std::vector<ParamTensor<double>> analytic = ParamTensorsOf(grads);
  ASSERT_EQ(values.size(), analytic.size());
  for (size_t i = 0; i < values.size(); ++i) {
    ASSERT_EQ(values[i].size, analytic[i].size) << values[i].name;
    // About 40 elements spread over each tensor keep the test fast. emb.weight multiplies raw
    // positions (up to ~100 ft), so its step moves pre-activations 100× further: a smaller step
    // keeps them on the same side of LeakyReLU's kink.
    const double step = values[i].name == "emb.weight" ? 1e-6 : 1e-4;
    ExpectGradient(values[i].name, values[i].data, values[i].size, analytic[i].data, loss, 40,
                   step);
  }
}

// The masks of the three scenes below: the left lane empty; the ego alone; two neighbours.
SlotMask Without(std::initializer_list<int> slots) {
  SlotMask mask = kAllSlots;
  for (int slot : slots) mask &= static_cast<SlotMask>(~SlotBit(slot));
  return mask;
}
const SlotMask kMasks[3] = {Without({0, 1, 2}), SlotBit(kEgoSlot), Without({0, 2, 3, 6, 7, 8})};

// The scenes of SyntheticDataset(3, 7) with every empty slot's history set to `value`.
std::vector<float> WithEmptySlots(const Dataset& data, float value) {
  std::vector<float> scenes = data.scenes;
  for (int s = 0; s < 3; ++s) {
    for (int slot = 0; slot < kSlots; ++slot) {
      if (SlotPresent(kMasks[s], slot)) continue;
      std::fill_n(scenes.begin() + s * kSceneFloats + SceneIndex(slot, 0, 0),
                  kHistoryPoints * kCoords, value);
    }
  }
  return scenes;
}

TEST_P(ArchitectureGradientTest, MatchesFiniteDifferences) {
  const Dataset data = SyntheticDataset(3, 7);
  ExpectModelGradients(GetParam(), data.scenes.data(), nullptr, data.futures.data());
}

TEST_P(ArchitectureGradientTest, MatchesFiniteDifferencesWithEmptySlots) {
  const Dataset data = SyntheticDataset(3, 7);
  const std::vector<float> scenes = WithEmptySlots(data, std::nanf(""));
  ExpectModelGradients(GetParam(), scenes.data(), kMasks, data.futures.data());
}

// An empty slot's history is not read, so nothing of it reaches the loss or the gradient: the
// same bits whatever it holds. With interaction, the masks do change them.
TEST_P(ArchitectureGradientTest, EmptySlotsAreNotReadAndGetNoGradient) {
  const Dataset data = SyntheticDataset(3, 7);
  const ModelParams<float> p = InitParams(GetParam(), 11);
  TrainingWorkspace<float> ws;
  struct Run {
    float loss;
    TensorMap grads;
  };
  auto run = [&](const std::vector<float>& scenes, const SlotMask* masks) {
    ModelParams<float> grads;
    const float loss =
        LossAndGradients<float>(p, scenes.data(), masks, data.futures.data(), 3, ws, &grads);
    return Run{loss, TensorsFromParams(grads)};
  };
  const Run zeros = run(WithEmptySlots(data, 0.0f), kMasks);
  const Run huge = run(WithEmptySlots(data, 1e30f), kMasks);
  const Run nan = run(WithEmptySlots(data, std::nanf("")), kMasks);
  ASSERT_TRUE(std::isfinite(zeros.loss));
  EXPECT_EQ(zeros.loss, huge.loss);
  EXPECT_EQ(zeros.loss, nan.loss);
  for (const auto& [name, tensor] : zeros.grads) {
    EXPECT_EQ(tensor.data, huge.grads.at(name).data) << name;
    EXPECT_EQ(tensor.data, nan.grads.at(name).data) << name;
  }
  const Run complete = run(data.scenes, nullptr);
  if (TraitsOf(GetParam()).encodes_all_slots) {
    EXPECT_NE(zeros.loss, complete.loss);
  } else {
    EXPECT_EQ(zeros.loss, complete.loss);
    EXPECT_EQ(zeros.grads.at("enc.weight_hh_l0").data, complete.grads.at("enc.weight_hh_l0").data);
  }
}

INSTANTIATE_TEST_SUITE_P(AllNeural, ArchitectureGradientTest,
                         ::testing::Values(Architecture::kCnnLstm, Architecture::kFcLstm,
                                           Architecture::kInteractionOnly,
                                           Architecture::kVanillaLstm),
                         [](const auto& info) {
                           return std::string(ArchitectureName(info.param));
                         });

}  // namespace
}  // namespace trajpred
