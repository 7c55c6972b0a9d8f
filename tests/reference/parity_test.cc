// Parity of the C++ core with the PyTorch reference (trajpred_ref.py), in both directions:
// weights PyTorch wrote with save_safetensors(state_dict()) are served unchanged and give
// PyTorch's futures, and weights the core writes load into the PyTorch module and give the
// core's futures; both with every slot present and with empty slots (the reference's own
// implementation of the convention, which never reads an empty slot's history: the fixtures
// hold NaN there). Fixtures are generated at test time by make_parity_case.py.
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "gtest/gtest.h"
#include "model/core/architecture.h"
#include "model/core/model_params.h"
#include "model/core/predictor.h"
#include "model/weights/model_file.h"
#include "model/weights/safetensors.h"
#include "model/weights/sha256.h"
#include "nlohmann/json.hpp"
#include "util/file_io.h"

namespace trajpred {
namespace {

namespace fs = std::filesystem;

// The parity tolerance: 1e-5 relative, 1e-4 ft absolute (either suffices, as numpy.allclose).
constexpr double kRelTol = 1e-5;
constexpr double kAbsTolFeet = 1e-4;

// 150 scenes: two full chunks of 64 and a partial one; the 37-scene prefix is a partial chunk.
constexpr int kBatch = 150;
constexpr int kSmallBatch = 37;

// A fresh directory that removes itself.
class TempDir {
 public:
  TempDir() {
    std::string tmpl = (fs::path(testing::TempDir()) / "trajpred_parity_XXXXXX").string();
    if (mkdtemp(tmpl.data()) != nullptr) path_ = tmpl;
  }
  ~TempDir() {
    std::error_code ignored;
    if (!path_.empty()) fs::remove_all(path_, ignored);
  }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

std::string Quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

// Outcome of running make_parity_case.py.
struct ScriptRun {
  bool skipped = false;  // no interpreter or no torch: the test skips, saying why.
  std::string error;     // non-empty: the test fails with this.
  std::string skip_reason;
};

ScriptRun RunScript(const std::vector<std::string>& args) {
  ScriptRun run;
  const std::string python = TRAJPRED_PYTHON;
  if (python.empty() || !fs::exists(python)) {
    run.skipped = true;
    run.skip_reason = absl::StrCat(
        "no Python interpreter for the PyTorch reference (CMake's "
        "Python3_EXECUTABLE is '",
        python, "')");
    return run;
  }
  std::vector<std::string> quoted = {Quote(python), Quote(TRAJPRED_PARITY_SCRIPT)};
  for (const std::string& a : args) quoted.push_back(Quote(a));
  const std::string command = absl::StrJoin(quoted, " ");
  const int status = std::system(command.c_str());
  if (status != -1 && WIFEXITED(status) && WEXITSTATUS(status) == 77) {
    run.skipped = true;
    run.skip_reason = absl::StrCat(python,
                                   " cannot import torch (Debian: apt-get install "
                                   "python3-torch)");
  } else if (status == -1 || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    run.error = absl::StrCat("`", command, "` failed with status ", status);
  }
  return run;
}

std::vector<float> ReadFloats(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::vector<float> floats(bytes.size() / sizeof(float));
  std::memcpy(floats.data(), bytes.data(), floats.size() * sizeof(float));
  return floats;
}

// Little-endian uint16 slot masks, as make_parity_case.py writes them.
std::vector<SlotMask> ReadMasks(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(in)),
                                   std::istreambuf_iterator<char>());
  std::vector<SlotMask> masks(bytes.size() / 2);
  for (size_t i = 0; i < masks.size(); ++i) {
    masks[i] = static_cast<SlotMask>(bytes[2 * i] | bytes[2 * i + 1] << 8);
  }
  return masks;
}

void WriteMasks(const fs::path& path, const std::vector<SlotMask>& masks) {
  std::ofstream out(path, std::ios::binary);
  for (SlotMask m : masks) {
    const char bytes[2] = {static_cast<char>(m & 0xff), static_cast<char>(m >> 8)};
    out.write(bytes, 2);
  }
}

void WriteFloats(const fs::path& path, const std::vector<float>& floats) {
  std::ofstream out(path, std::ios::binary);
  out.write(reinterpret_cast<const char*>(floats.data()),
            static_cast<std::streamsize>(floats.size() * sizeof(float)));
}

// Every value of `got` within tolerance of `want`; on failure, how many are off and the worst.
testing::AssertionResult FuturesMatch(const std::vector<float>& got,
                                      const std::vector<float>& want) {
  if (got.size() != want.size()) {
    return testing::AssertionFailure() << got.size() << " values, expected " << want.size();
  }
  int bad = 0;
  size_t worst = 0;
  double worst_excess = -1;
  double max_abs = 0;
  for (size_t k = 0; k < got.size(); ++k) {
    const double err = std::abs(static_cast<double>(got[k]) - want[k]);
    const double tol = kAbsTolFeet + kRelTol * std::abs(static_cast<double>(want[k]));
    max_abs = std::max(max_abs, std::isnan(err) ? INFINITY : err);
    if (!(err <= tol)) {
      ++bad;
      if (std::isnan(err) || err - tol > worst_excess) {
        worst_excess = std::isnan(err) ? INFINITY : err - tol;
        worst = k;
      }
    }
  }
  if (bad == 0) return testing::AssertionSuccess() << "max |error| " << max_abs << " ft";
  const size_t scene = worst / kFutureFloats;
  const size_t point = worst % kFutureFloats / kCoords;
  const size_t coord = worst % kCoords;
  return testing::AssertionFailure()
         << bad << " of " << got.size() << " values off; worst at scene " << scene << ", point "
         << point << ", " << (coord == 0 ? "x" : "y") << ": got " << got[worst] << ", PyTorch "
         << want[worst];
}

// The futures of scenes [first, first + count) in one call, with their masks if any are given.
std::vector<float> PredictRange(const Predictor& predictor, const std::vector<float>& scenes,
                                int first, int count, const std::vector<SlotMask>& masks = {}) {
  std::vector<float> futures(static_cast<size_t>(count) * kFutureFloats);
  absl::Span<const float> in(scenes.data() + static_cast<size_t>(first) * kSceneFloats,
                             static_cast<size_t>(count) * kSceneFloats);
  absl::Span<const SlotMask> in_masks;
  if (!masks.empty()) in_masks = absl::MakeConstSpan(masks.data() + first, count);
  EXPECT_TRUE(predictor.Predict(in, in_masks, absl::MakeSpan(futures)).ok());
  return futures;
}

std::vector<float> Slice(const std::vector<float>& v, size_t begin, size_t size) {
  return std::vector<float>(v.begin() + begin, v.begin() + begin + size);
}

class ParityTest : public testing::TestWithParam<Architecture> {
 protected:
  std::string arch_name() const { return std::string(ArchitectureName(GetParam())); }
};

// The C++ reader keeps every tensor of PyTorch's state_dict() bit for bit: reading the file and
// converting to the core's layout and back gives the bytes PyTorch hashed.
void ExpectTensorsUnchanged(Architecture arch, const fs::path& model_path,
                            const fs::path& manifest_path) {
  std::ifstream manifest_in(manifest_path);
  const nlohmann::json manifest = nlohmann::json::parse(manifest_in);
  absl::StatusOr<std::string> bytes = ReadFileBytes(model_path.string());
  ASSERT_TRUE(bytes.ok()) << bytes.status();
  absl::StatusOr<SafetensorsContents> contents = ParseSafetensors(*bytes);
  ASSERT_TRUE(contents.ok()) << contents.status();
  absl::StatusOr<ModelParams<float>> params = ParamsFromTensors(arch, contents->tensors);
  ASSERT_TRUE(params.ok()) << params.status();
  const TensorMap round_trip = TensorsFromParams(*params);

  std::vector<std::string> names;
  for (const auto& [name, unused] : round_trip) names.push_back(name);
  std::vector<std::string> torch_names;
  for (const auto& [name, unused] : manifest.items()) torch_names.push_back(name);
  std::sort(torch_names.begin(), torch_names.end());
  ASSERT_EQ(names, torch_names);
  for (const auto& [name, tensor] : round_trip) {
    EXPECT_EQ(tensor.shape, manifest[name]["shape"].get<std::vector<int64_t>>()) << name;
    const absl::string_view data(reinterpret_cast<const char*>(tensor.data.data()),
                                 tensor.data.size() * sizeof(float));
    EXPECT_EQ(Sha256Hex(data), manifest[name]["sha256"].get<std::string>()) << name;
  }
}

// PyTorch → C++: the file PyTorch saved from state_dict() loads unchanged and predicts what
// PyTorch predicted, in one batch, in chunk-sized and odd-sized batches, and one scene at a time.
TEST_P(ParityTest, TorchStateDictServedUnchanged) {
  TempDir dir;
  ASSERT_FALSE(dir.path().empty()) << "cannot create a temporary directory";
  const ScriptRun run = RunScript(
      {"torch-models", dir.path().string(), std::to_string(kBatch), "20201001", arch_name()});
  if (run.skipped) GTEST_SKIP() << run.skip_reason;
  ASSERT_EQ(run.error, "");
  const std::vector<float> scenes = ReadFloats(dir.path() / (arch_name() + ".scenes.f32"));
  ASSERT_EQ(scenes.size(), kBatch * kSceneFloats);

  for (const std::string variant : {"default", "scaled"}) {
    SCOPED_TRACE(variant + " weights");
    const fs::path stem = dir.path() / (arch_name() + "." + variant);
    const fs::path model_path = stem.string() + ".safetensors";
    ExpectTensorsUnchanged(GetParam(), model_path, stem.string() + ".tensors.json");

    absl::StatusOr<LoadedModel> model = LoadModelFile(model_path.string());
    ASSERT_TRUE(model.ok()) << model.status();
    EXPECT_EQ(model->architecture, GetParam());
    EXPECT_EQ(model->metadata["units"], "ft");
    EXPECT_EQ(model->metadata["variant"], variant);
    const std::vector<float> want = ReadFloats(stem.string() + ".futures.f32");
    ASSERT_EQ(want.size(), kBatch * kFutureFloats);
    const Predictor& predictor = *model->predictor;

    const testing::AssertionResult all =
        FuturesMatch(PredictRange(predictor, scenes, 0, kBatch), want);
    EXPECT_TRUE(all) << "batch of " << kBatch;
    std::printf("%s, %s weights, batch of %d: %s\n", arch_name().c_str(), variant.c_str(), kBatch,
                all.message());
    for (int count : {kSmallBatch, 64, 65}) {
      EXPECT_TRUE(
          FuturesMatch(PredictRange(predictor, scenes, kBatch - count, count),
                       Slice(want, (kBatch - count) * kFutureFloats, count * kFutureFloats)))
          << "batch of the last " << count << " scenes";
    }
    for (int s = 0; s < kBatch; ++s) {
      ASSERT_TRUE(FuturesMatch(PredictRange(predictor, scenes, s, 1),
                               Slice(want, s * kFutureFloats, kFutureFloats)))
          << "scene " << s << " alone";
    }

    // With empty slots: the served path as above, and the layer code (what training
    // differentiates) in one batch.
    const std::vector<float> masked_scenes =
        ReadFloats(dir.path() / (arch_name() + ".masked_scenes.f32"));
    const std::vector<SlotMask> masks = ReadMasks(dir.path() / (arch_name() + ".masks.u16"));
    ASSERT_EQ(masked_scenes.size(), kBatch * kSceneFloats);
    ASSERT_EQ(masks.size(), static_cast<size_t>(kBatch));
    const std::vector<float> masked_want = ReadFloats(stem.string() + ".masked_futures.f32");
    ASSERT_EQ(masked_want.size(), kBatch * kFutureFloats);
    const testing::AssertionResult masked =
        FuturesMatch(PredictRange(predictor, masked_scenes, 0, kBatch, masks), masked_want);
    EXPECT_TRUE(masked) << "batch of " << kBatch << " with empty slots";
    std::printf("%s, %s weights, batch of %d with empty slots: %s\n", arch_name().c_str(),
                variant.c_str(), kBatch, masked.message());
    for (int count : {kSmallBatch, 64, 65}) {
      EXPECT_TRUE(
          FuturesMatch(PredictRange(predictor, masked_scenes, kBatch - count, count, masks),
                       Slice(masked_want, (kBatch - count) * kFutureFloats, count * kFutureFloats)))
          << "batch of the last " << count << " scenes with empty slots";
    }
    for (int s = 0; s < kBatch; ++s) {
      ASSERT_TRUE(FuturesMatch(PredictRange(predictor, masked_scenes, s, 1, masks),
                               Slice(masked_want, s * kFutureFloats, kFutureFloats)))
          << "scene " << s << " alone, with empty slots";
    }
    absl::StatusOr<std::string> bytes = ReadFileBytes(model_path.string());
    ASSERT_TRUE(bytes.ok()) << bytes.status();
    absl::StatusOr<SafetensorsContents> contents = ParseSafetensors(*bytes);
    ASSERT_TRUE(contents.ok()) << contents.status();
    absl::StatusOr<ModelParams<float>> params = ParamsFromTensors(GetParam(), contents->tensors);
    ASSERT_TRUE(params.ok()) << params.status();
    EXPECT_TRUE(FuturesMatch(
        PredictRange(*MakeLayerPredictor(*params), masked_scenes, 0, kBatch, masks), masked_want))
        << "layer code, batch of " << kBatch << " with empty slots";
  }
}

// Plausible scenes made on the C++ side: the canary scene with per-slot offsets, speeds and
// noise, so that this direction does not depend on the reference's scene generator.
std::vector<float> CppScenes(int n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> noise(0.0f, 0.05f);
  std::uniform_real_distribution<float> gap(30.0f, 120.0f);
  std::uniform_real_distribution<float> speed(30.0f, 80.0f);
  std::normal_distribution<float> drift(0.0f, 2.0f);
  std::vector<float> scenes(static_cast<size_t>(n) * kSceneFloats);
  for (int s = 0; s < n; ++s) {
    for (int slot = 0; slot < kSlots; ++slot) {
      const float x0 = slot == kEgoSlot ? 0.0f : 12.0f * static_cast<float>(slot / 3 - 1);
      const float y0 = slot == kEgoSlot ? 0.0f : static_cast<float>(slot % 3 - 1) * gap(rng);
      const float v = speed(rng);
      const float dx = drift(rng);
      for (int t = 0; t < kHistoryPoints; ++t) {
        const float ago = static_cast<float>((kHistoryPoints - 1 - t) * kHistoryStepSeconds);
        float* point = scenes.data() + s * kSceneFloats + SceneIndex(slot, t, 0);
        point[0] = x0 - dx * ago + noise(rng);
        point[1] = y0 - v * ago + noise(rng);
      }
    }
  }
  return scenes;
}

// Slot masks made on the C++ side: scene s with s mod 9 of its neighbours empty, drawn from the
// seed; and the scenes with NaN in every empty slot.
std::vector<SlotMask> CppMasks(int n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<SlotMask> masks;
  for (int s = 0; s < n; ++s) {
    std::vector<int> neighbours;
    for (int slot = 0; slot < kSlots; ++slot) {
      if (slot != kEgoSlot) neighbours.push_back(slot);
    }
    std::shuffle(neighbours.begin(), neighbours.end(), rng);
    SlotMask mask = kAllSlots;
    for (int k = 0; k < s % kSlots; ++k) mask &= static_cast<SlotMask>(~SlotBit(neighbours[k]));
    masks.push_back(mask);
  }
  return masks;
}

std::vector<float> WithNanInEmptySlots(std::vector<float> scenes,
                                       const std::vector<SlotMask>& masks) {
  for (size_t s = 0; s < masks.size(); ++s) {
    for (int slot = 0; slot < kSlots; ++slot) {
      if (SlotPresent(masks[s], slot)) continue;
      std::fill_n(scenes.begin() + s * kSceneFloats + SceneIndex(slot, 0, 0),
                  kHistoryPoints * kCoords, std::nanf(""));
    }
  }
  return scenes;
}

// C++ → PyTorch: a file the core writes loads into the PyTorch module with strict
// load_state_dict, and PyTorch's futures are the core's.
TEST_P(ParityTest, CppWeightsLoadIntoTorch) {
  TempDir dir;
  ASSERT_FALSE(dir.path().empty()) << "cannot create a temporary directory";
  const fs::path model_path = dir.path() / "cpp.safetensors";
  const fs::path scenes_path = dir.path() / "cpp.scenes.f32";
  const fs::path futures_path = dir.path() / "torch.futures.f32";
  // Scaled as the "scaled" variant of make_parity_case.py, so that futures are feet.
  ModelParams<float> params = InitParams(GetParam(), 42);
  if (TraitsOf(GetParam()).has_weights) {
    params.emb.weight /= 30.0f;
    params.out.weight *= 30.0f;
    params.out.bias *= 30.0f;
  }
  ASSERT_TRUE(SaveModelFile(model_path.string(), params, {{"source", "parity_test"}}).ok());
  const std::vector<float> scenes = CppScenes(kSmallBatch, 42);
  WriteFloats(scenes_path, scenes);
  // The same scenes with empty slots, NaN in them.
  const fs::path masks_path = dir.path() / "cpp.masks.u16";
  const fs::path masked_scenes_path = dir.path() / "cpp.masked_scenes.f32";
  const fs::path masked_futures_path = dir.path() / "torch.masked_futures.f32";
  const std::vector<SlotMask> masks = CppMasks(kSmallBatch, 43);
  const std::vector<float> masked_scenes = WithNanInEmptySlots(scenes, masks);
  WriteMasks(masks_path, masks);
  WriteFloats(masked_scenes_path, masked_scenes);

  ScriptRun run = RunScript(
      {"torch-predict", model_path.string(), scenes_path.string(), futures_path.string()});
  if (run.skipped) GTEST_SKIP() << run.skip_reason;
  ASSERT_EQ(run.error, "");
  run = RunScript({"torch-predict-masked", model_path.string(), masked_scenes_path.string(),
                   masks_path.string(), masked_futures_path.string()});
  ASSERT_EQ(run.error, "");

  std::unique_ptr<Predictor> predictor = MakePredictor(params);
  EXPECT_TRUE(
      FuturesMatch(PredictRange(*predictor, scenes, 0, kSmallBatch), ReadFloats(futures_path)));
  EXPECT_TRUE(FuturesMatch(PredictRange(*predictor, masked_scenes, 0, kSmallBatch, masks),
                           ReadFloats(masked_futures_path)))
      << "with empty slots";
}

INSTANTIATE_TEST_SUITE_P(AllArchitectures, ParityTest, testing::ValuesIn(AllArchitectures()),
                         [](const testing::TestParamInfo<Architecture>& info) {
                           return std::string(ArchitectureName(info.param));
                         });

}  // namespace
}  // namespace trajpred
