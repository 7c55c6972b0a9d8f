// The packed forward kernels (model/kernels) against the layer code they replace in serving,
// for every neural architecture and every instruction set this CPU has: the same futures to
// within rounding (the kernels sum in another order, and with AVX2 fuse multiply–adds), on
// random weights and on the shipped trained models, for batches around the chunk size.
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

using ::trajpred::testing::RandomScenes;

// Futures are tens to hundreds of feet; rounding differences are around 1e-5 ft.
constexpr double kTolFeet = 2e-4;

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

// The largest |packed − layer| over n scenes, in feet; fails on a non-finite future.
double MaxDifference(const ModelParams<float>& params, Isa isa, const std::vector<float>& scenes) {
  const size_t n = scenes.size() / kSceneFloats;
  std::vector<float> packed(n * kFutureFloats), layer(n * kFutureFloats);
  EXPECT_TRUE(MakePredictor(params, isa)->Predict(scenes, absl::MakeSpan(packed)).ok());
  EXPECT_TRUE(MakeLayerPredictor(params)->Predict(scenes, absl::MakeSpan(layer)).ok());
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
