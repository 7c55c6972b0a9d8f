// The bf16 forward kernel (Precision::kBf16, model/kernels/isa.h) against the fp32 kernels, for
// every neural architecture, on random weights and the shipped models, with every slot present
// and with empty slots; the precision's names and the CPU feature it needs.
//
// The tolerance comes from bf16's 8-bit significand, not from the results: rounding to the
// nearest bf16 moves a value by at most u = 2⁻⁸ of itself, so each term of a product of a
// rounded weight and a rounded input is off by at most 2u (+ u²; fp32 summing adds nothing of
// that size). The test allows the answers that relative error, 2u of their own scale (the
// largest |answer| of the batch), plus the fp32 kernels' own rounding (kFp32TolFeet). This is
// not a proven bound through 40 recurrent steps (the σ/tanh gates and the forget gate keep
// errors from growing there, but nothing here proves it): it says the network as a whole
// loses no more than one product's rounding.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "absl/strings/match.h"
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

constexpr double kFp32TolFeet = 2e-4;  // packed_kernels_test.cc: the fp32 kernels' rounding

std::vector<float> Futures(const Predictor& predictor, const std::vector<float>& scenes,
                           const std::vector<SlotMask>& masks) {
  std::vector<float> futures(scenes.size() / kSceneFloats * kFutureFloats);
  EXPECT_TRUE(predictor.Predict(scenes, masks, absl::MakeSpan(futures)).ok());
  return futures;
}

double MaxDifference(const std::vector<float>& a, const std::vector<float>& b) {
  double worst = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_TRUE(std::isfinite(a[i])) << "future value " << i;
    worst = std::max(worst, std::abs(static_cast<double>(a[i]) - b[i]));
  }
  return worst;
}

constexpr double kUnitRoundoff = 1.0 / 256;  // bf16: 8 significant bits, to nearest

struct Comparison {
  double bf16 = 0;       // max |bf16 kernel − fp32|, feet
  double tolerance = 0;  // 2u · max |fp32| + kFp32TolFeet
};

Comparison Compare(const ModelParams<float>& params, const std::vector<float>& scenes,
                   const std::vector<SlotMask>& masks = {}) {
  const std::vector<float> fp32 = Futures(*MakePredictor(params), scenes, masks);
  absl::StatusOr<std::unique_ptr<Predictor>> bf16 = MakePredictorIn(params, Precision::kBf16);
  EXPECT_TRUE(bf16.ok()) << bf16.status();
  double scale = 0;
  for (float v : fp32) scale = std::max(scale, std::abs(static_cast<double>(v)));
  Comparison c;
  c.bf16 = MaxDifference(Futures(**bf16, scenes, masks), fp32);
  c.tolerance = 2 * kUnitRoundoff * scale + kFp32TolFeet;
  return c;
}

class Bf16KernelTest : public ::testing::TestWithParam<Architecture> {
 protected:
  void SetUp() override {
    if (!PrecisionSupported(Precision::kBf16)) {
      GTEST_SKIP() << "this CPU lacks AVX512_BF16 (or AVX-512F/BW): the bf16 kernel cannot run";
    }
  }
};

TEST_P(Bf16KernelTest, MatchesFp32OnRandomWeights) {
  const ModelParams<float> params = InitParams(GetParam(), 21);
  for (int n : {1, 2, 3, 4, 5, 31, 32, 33, 100}) {
    const Comparison c = Compare(params, RandomScenes(n, 70 + n));
    EXPECT_LT(c.bf16, c.tolerance) << n << " scenes";
  }
}

// Every count of empty neighbours, the empty slots holding NaN, which neither kernel may read.
TEST_P(Bf16KernelTest, MatchesFp32WithEmptySlots) {
  const ModelParams<float> params = InitParams(GetParam(), 22);
  for (int n : {1, 2, 9, 32, 33, 100}) {
    std::vector<float> scenes = RandomScenes(n, 80 + n);
    std::vector<SlotMask> masks = RandomMasks(std::max(n, kSlots), 90 + n);
    masks.erase(masks.begin(), masks.end() - n);
    FillEmptySlots(scenes, masks, std::nanf(""));
    const Comparison c = Compare(params, scenes, masks);
    EXPECT_LT(c.bf16, c.tolerance) << n << " scenes";
  }
}

TEST_P(Bf16KernelTest, MatchesFp32OnShippedModel) {
  const std::string path = absl::StrCat(TRAJPRED_SOURCE_DIR, "/models/",
                                        ArchitectureName(GetParam()), "_us101.safetensors");
  absl::StatusOr<std::string> bytes = ReadFileBytes(path);
  ASSERT_TRUE(bytes.ok()) << bytes.status();
  absl::StatusOr<SafetensorsContents> contents = ParseSafetensors(*bytes);
  ASSERT_TRUE(contents.ok()) << contents.status();
  absl::StatusOr<ModelParams<float>> params = ParamsFromTensors(GetParam(), contents->tensors);
  ASSERT_TRUE(params.ok()) << params.status();
  const Comparison c = Compare(*params, RandomScenes(500, 17));
  std::printf("%s: max |bf16 − fp32| over 500 random scenes = %.3g m (tolerance %.3g m)\n",
              std::string(ArchitectureName(GetParam())).c_str(), c.bf16 * kMetresPerFoot,
              c.tolerance * kMetresPerFoot);
  EXPECT_LT(c.bf16, c.tolerance);
}

// A scene's future does not depend on the batch it is in, nor on whether a full mask is given.
TEST_P(Bf16KernelTest, BatchAndFullMaskDoNotChangeAScenesFuture) {
  absl::StatusOr<std::unique_ptr<Predictor>> predictor =
      MakePredictorIn(InitParams(GetParam(), 5), Precision::kBf16);
  ASSERT_TRUE(predictor.ok()) << predictor.status();
  const std::vector<float> scenes = RandomScenes(70, 3);
  const std::vector<float> batch = Futures(**predictor, scenes, {});
  const std::vector<float> full =
      Futures(**predictor, scenes, std::vector<SlotMask>(70, kAllSlots));
  EXPECT_EQ(batch, full);
  for (int s : {0, 31, 32, 69}) {
    const std::vector<float> scene(scenes.begin() + s * kSceneFloats,
                                   scenes.begin() + (s + 1) * kSceneFloats);
    const std::vector<float> one = Futures(**predictor, scene, {});
    EXPECT_TRUE(std::equal(one.begin(), one.end(), batch.begin() + s * kFutureFloats))
        << "scene " << s;
  }
}

TEST_P(Bf16KernelTest, NonFiniteInputGivesNonFiniteOutput) {
  std::vector<float> scene = RandomScenes(1, 2);
  scene[SceneIndex(kEgoSlot, 7, 1)] = std::nanf("");
  absl::StatusOr<std::unique_ptr<Predictor>> predictor =
      MakePredictorIn(InitParams(GetParam(), 1), Precision::kBf16);
  ASSERT_TRUE(predictor.ok()) << predictor.status();
  for (float v : Futures(**predictor, scene, {})) EXPECT_TRUE(std::isnan(v));
}

std::vector<Architecture> NeuralArchitectures() {
  std::vector<Architecture> archs;
  for (Architecture arch : AllArchitectures()) {
    if (TraitsOf(arch).has_weights) archs.push_back(arch);
  }
  return archs;
}

INSTANTIATE_TEST_SUITE_P(AllArchitectures, Bf16KernelTest,
                         ::testing::ValuesIn(NeuralArchitectures()),
                         [](const ::testing::TestParamInfo<Architecture>& info) {
                           return std::string(ArchitectureName(info.param));
                         });

TEST(PrecisionTest, NamesParse) {
  EXPECT_EQ(PrecisionName(Precision::kFp32), "fp32");
  EXPECT_EQ(PrecisionName(Precision::kBf16), "bf16");
  EXPECT_EQ(*ParsePrecision("fp32"), Precision::kFp32);
  EXPECT_EQ(*ParsePrecision("bf16"), Precision::kBf16);
  for (const char* bad : {"", "BF16", "fp16", "bf16 ", "float"}) {
    absl::StatusOr<Precision> p = ParsePrecision(bad);
    ASSERT_FALSE(p.ok()) << bad;
    EXPECT_EQ(p.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_TRUE(absl::StrContains(p.status().message(), "fp32 or bf16")) << p.status();
  }
  EXPECT_TRUE(PrecisionSupported(Precision::kFp32));
}

// The CPU's flags as the kernel reads them (/proc/cpuinfo), or empty where it is not there.
std::string CpuFlags() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line)) {
    if (absl::StartsWith(line, "flags")) return absl::StrCat(line, " ");
  }
  return "";
}

// bf16 is offered exactly where the CPU (and its OS) has the instructions, and asking for it
// elsewhere is an error naming them, never a silent fp32.
TEST(PrecisionTest, Bf16OnlyWithTheCpuFeature) {
  const std::string flags = CpuFlags();
  if (flags.empty()) GTEST_SKIP() << "no /proc/cpuinfo to check the CPU flags against";
  const bool has = absl::StrContains(flags, " avx512f ") &&
                   absl::StrContains(flags, " avx512bw ") &&
                   absl::StrContains(flags, " avx512_bf16 ");
  EXPECT_EQ(PrecisionSupported(Precision::kBf16), has);
  absl::StatusOr<std::unique_ptr<Predictor>> p =
      MakePredictorIn(InitParams(Architecture::kVanillaLstm, 1), Precision::kBf16);
  if (has) {
    EXPECT_TRUE(p.ok()) << p.status();
  } else {
    ASSERT_FALSE(p.ok());
    EXPECT_EQ(p.status().code(), absl::StatusCode::kFailedPrecondition);
    EXPECT_TRUE(absl::StrContains(p.status().message(), "AVX512_BF16")) << p.status();
  }
  // constant_velocity has no weights: any precision serves it.
  EXPECT_TRUE(
      MakePredictorIn(InitParams(Architecture::kConstantVelocity, 1), Precision::kBf16).ok());
}

}  // namespace
}  // namespace trajpred
