// The packed forward kernels (model/kernels) against the layer code they replace in serving,
// for every neural architecture and every instruction set this CPU has: the same futures to
// within rounding (the kernels sum in another order, and with AVX2 fuse multiply–adds), on
// random weights and on the shipped trained models, for batches around the chunk size, with
// every slot present and with empty slots.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"
#include "model/core/architecture.h"
#include "model/core/model_params.h"
#include "model/core/predictor.h"
#include "model/kernels/isa.h"
#include "model/weights/safetensors.h"
#include "tests/model/test_util.h"
#include "util/file_io.h"

namespace trajpred {
namespace {

using ::trajpred::testing::FillEmptySlots;
using ::trajpred::testing::RandomMasks;
using ::trajpred::testing::RandomScenes;

// Futures are tens to hundreds of feet; rounding differences are around 1e-5 ft.
constexpr double kTolFeet = 2e-4;
// The shipped models were trained on complete scenes only, and on scenes with empty slots the
// shipped interaction_only amplifies rounding: measured against a forward pass in double, the
// packed kernels are off by up to 7e-4 ft and the layer code by up to 1.6e-3 ft there (both
// under 1.3e-4 ft on complete scenes, and for the other architectures with empty slots).
constexpr double kShippedEmptySlotsTolFeet = 4e-3;

struct Case {
  Architecture arch;
  Isa isa;
};

std::string CaseName(const ::testing::TestParamInfo<Case>& info) {
  return absl::StrCat(ArchitectureName(info.param.arch), "_", IsaName(info.param.isa));
}

std::vector<Case> AllCases() {
  std::vector<Case> cases;
  for (Architecture arch : AllArchitectures()) {
    if (!TraitsOf(arch).has_weights) continue;
    for (Isa isa : kAllIsas) cases.push_back({arch, isa});
  }
  return cases;
}

// The largest |packed − layer| over n scenes with their masks (none: every slot present), in
// feet; fails on a non-finite future.
double MaxDifference(const ModelParams<float>& params, Isa isa, const std::vector<float>& scenes,
                     const std::vector<SlotMask>& masks = {}) {
  const size_t n = scenes.size() / kSceneFloats;
  std::vector<float> packed(n * kFutureFloats), layer(n * kFutureFloats);
  EXPECT_TRUE(MakePredictor(params, isa)->Predict(scenes, masks, absl::MakeSpan(packed)).ok());
  EXPECT_TRUE(MakeLayerPredictor(params)->Predict(scenes, masks, absl::MakeSpan(layer)).ok());
  double worst = 0;
  for (size_t i = 0; i < packed.size(); ++i) {
    EXPECT_TRUE(std::isfinite(packed[i])) << "future value " << i;
    worst = std::max(worst, std::abs(static_cast<double>(packed[i]) - layer[i]));
  }
  return worst;
}

class PackedKernelsTest : public ::testing::TestWithParam<Case> {
 protected:
  void SetUp() override {
    if (!IsaSupported(GetParam().isa))
      GTEST_SKIP() << "this CPU has no " << IsaName(GetParam().isa);
  }
};

TEST_P(PackedKernelsTest, MatchesLayerCodeOnRandomWeights) {
  const ModelParams<float> params = InitParams(GetParam().arch, 11);
  // One scene, a few, and around the kernels' chunk of 32 scenes.
  for (int n : {1, 2, 3, 4, 5, 31, 32, 33, 100}) {
    const double worst = MaxDifference(params, GetParam().isa, RandomScenes(n, 40 + n));
    EXPECT_LT(worst, kTolFeet) << n << " scenes";
  }
}

// Every count of empty neighbours, the empty slots holding NaN, which neither path may read.
TEST_P(PackedKernelsTest, MatchesLayerCodeWithEmptySlots) {
  const ModelParams<float> params = InitParams(GetParam().arch, 12);
  for (int n : {1, 2, 3, 4, 5, 9, 31, 32, 33, 100}) {
    std::vector<float> scenes = RandomScenes(n, 50 + n);
    // For n < 9, the masks of scenes 9 − n … 8, the emptiest ones.
    std::vector<SlotMask> masks = RandomMasks(std::max(n, kSlots), 60 + n);
    masks.erase(masks.begin(), masks.end() - n);
    FillEmptySlots(scenes, masks, std::nanf(""));
    const double worst = MaxDifference(params, GetParam().isa, scenes, masks);
    EXPECT_LT(worst, kTolFeet) << n << " scenes";
  }
}

TEST_P(PackedKernelsTest, MatchesLayerCodeOnShippedModel) {
  const std::string path = absl::StrCat(TRAJPRED_SOURCE_DIR, "/models/",
                                        ArchitectureName(GetParam().arch), "_us101.safetensors");
  absl::StatusOr<std::string> bytes = ReadFileBytes(path);
  ASSERT_TRUE(bytes.ok()) << bytes.status();
  absl::StatusOr<SafetensorsContents> contents = ParseSafetensors(*bytes);
  ASSERT_TRUE(contents.ok()) << contents.status();
  absl::StatusOr<ModelParams<float>> params = ParamsFromTensors(GetParam().arch, contents->tensors);
  ASSERT_TRUE(params.ok()) << params.status();
  const double worst = MaxDifference(*params, GetParam().isa, RandomScenes(500, 7));
  // Printed so that the documented figure can be checked against a run.
  std::printf("%s, %s: max |packed − layer| over 500 scenes = %.3g m\n",
              std::string(ArchitectureName(GetParam().arch)).c_str(),
              std::string(IsaName(GetParam().isa)).c_str(), worst * kMetresPerFoot);
  EXPECT_LT(worst, kTolFeet);
  const double masked =
      MaxDifference(*params, GetParam().isa, RandomScenes(500, 8), RandomMasks(500, 9));
  std::printf("%s, %s: with empty slots, max |packed − layer| over 500 scenes = %.3g m\n",
              std::string(ArchitectureName(GetParam().arch)).c_str(),
              std::string(IsaName(GetParam().isa)).c_str(), masked * kMetresPerFoot);
  EXPECT_LT(masked, kShippedEmptySlotsTolFeet);
}

TEST_P(PackedKernelsTest, ChunksDoNotChangeAScenesFuture) {
  const ModelParams<float> params = InitParams(GetParam().arch, 5);
  const std::vector<float> scenes = RandomScenes(70, 2);
  std::vector<float> batch(70 * kFutureFloats);
  std::unique_ptr<Predictor> predictor = MakePredictor(params, GetParam().isa);
  ASSERT_TRUE(predictor->Predict(scenes, absl::MakeSpan(batch)).ok());
  for (int s : {0, 31, 32, 69}) {
    std::vector<float> one(kFutureFloats);
    ASSERT_TRUE(predictor
                    ->Predict(absl::MakeConstSpan(scenes.data() + s * kSceneFloats, kSceneFloats),
                              absl::MakeSpan(one))
                    .ok());
    for (size_t k = 0; k < kFutureFloats; ++k) {
      EXPECT_NEAR(one[k], batch[s * kFutureFloats + k], kTolFeet) << "scene " << s;
    }
  }
}

TEST_P(PackedKernelsTest, NonFiniteInputGivesNonFiniteOutput) {
  std::vector<float> scene = RandomScenes(1, 2);
  scene[SceneIndex(kEgoSlot, 7, 1)] = std::nanf("");
  std::vector<float> future(kFutureFloats);
  ASSERT_TRUE(MakePredictor(InitParams(GetParam().arch, 1), GetParam().isa)
                  ->Predict(scene, absl::MakeSpan(future))
                  .ok());
  for (float v : future) EXPECT_TRUE(std::isnan(v));
}

INSTANTIATE_TEST_SUITE_P(AllArchitectures, PackedKernelsTest, ::testing::ValuesIn(AllCases()),
                         CaseName);

TEST(IsaTest, BaselineIsAlwaysSupportedAndNamed) {
  EXPECT_TRUE(IsaSupported(Isa::kBaseline));
  EXPECT_EQ(IsaName(Isa::kBaseline), "baseline");
  EXPECT_EQ(IsaName(Isa::kAvx2), "avx2");
  EXPECT_TRUE(IsaSupported(SelectedIsa()));
}

}  // namespace
}  // namespace trajpred
