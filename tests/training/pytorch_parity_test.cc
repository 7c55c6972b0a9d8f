// Parity with PyTorch 1.13 (tests/reference/trajpred_ref.py): from the same initial weights and
// the same batch, the loss and every gradient agree; after 50 Adam steps on the same batches
// the weights still agree. Both with every slot present and with empty slots, where the
// reference (TrajPred.forward with masks) has its own implementation of the convention and the
// empty slots hold NaN on both sides. The Python side is generated into a temporary directory
// and run with the interpreter CMake found (Debian's, which has python3-torch); the test skips,
// saying so, when that interpreter or torch is missing.
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"
#include "model/core/model_params.h"
#include "model/training/adam.h"
#include "model/training/model_gradients.h"
#include "model/training/param_tensors.h"
#include "model/training/synthetic_dataset.h"
#include "model/weights/model_file.h"
#include "model/weights/safetensors.h"
#include "tests/model/test_util.h"
#include "util/file_io.h"

namespace trajpred {
namespace {

constexpr int kBatch = 8;
constexpr int kSteps = 50;

constexpr const char* kScript = R"PY(
import struct, sys
sys.path.insert(0, sys.argv[1])
import torch
from trajpred_ref import (TrajPred, paper_loss, load_safetensors, save_safetensors,
                          masks_from_bits)
torch.set_num_threads(1)
base, archs, batch, steps = sys.argv[2], sys.argv[3].split(","), int(sys.argv[4]), int(sys.argv[5])
per = batch * (288 + 20)
def batches(name):
    raw = open(base + "/" + name, "rb").read()
    return torch.frombuffer(bytearray(raw), dtype=torch.float32)
raw = open(base + "/masks.bin", "rb").read()
all_masks = masks_from_bits(torch.frombuffer(bytearray(raw), dtype=torch.int16).to(torch.int64)
                            & 0xFFFF)
def run(arch, data, masks, suffix):
    def batch_at(k):
        chunk = data[k * per:(k + 1) * per]
        return (chunk[:batch * 288].reshape(batch, 9, 16, 2),
                None if masks is None else masks[k * batch:(k + 1) * batch],
                chunk[batch * 288:].reshape(batch, 10, 2))
    work = base + "/" + arch
    init, _ = load_safetensors(work + "/init.safetensors")
    model = TrajPred(arch)
    model.load_state_dict(init)
    scenes, scene_masks, futures = batch_at(0)
    loss = paper_loss(model(scenes, scene_masks), futures)
    loss.backward()
    save_safetensors(work + "/grads" + suffix + ".safetensors",
                     {n: p.grad for n, p in model.named_parameters()}, {"loss": repr(loss.item())})
    model.zero_grad()
    opt = torch.optim.Adam(model.parameters(), lr=1e-3, betas=(0.9, 0.999), eps=1e-8)
    for k in range(steps):
        scenes, scene_masks, futures = batch_at(k)
        opt.zero_grad()
        paper_loss(model(scenes, scene_masks), futures).backward()
        opt.step()
    save_safetensors(work + "/trained" + suffix + ".safetensors", model.state_dict())
for arch in archs:
    run(arch, batches("batches.bin"), None, "")
    run(arch, batches("masked_batches.bin"), all_masks, "_masked")
)PY";

struct Diff {
  double max_abs = 0;  // max |ours − torch|
  double max_rel = 0;  // max |ours − torch| / max |torch| over the tensor
};

Diff Compare(const Tensor& ours, const Tensor& torch) {
  Diff d;
  double scale = 0;
  for (float v : torch.data) scale = std::max(scale, std::abs(static_cast<double>(v)));
  for (size_t i = 0; i < ours.data.size(); ++i) {
    d.max_abs = std::max(d.max_abs, std::abs(static_cast<double>(ours.data[i]) - torch.data[i]));
  }
  d.max_rel = scale > 0 ? d.max_abs / scale : d.max_abs;
  return d;
}

const std::vector<Architecture> kNeural = {Architecture::kCnnLstm, Architecture::kFcLstm,
                                           Architecture::kInteractionOnly,
                                           Architecture::kVanillaLstm};

// PyTorch runs once for all four architectures (importing torch dominates its time), and one
// test covers them all, so that ctest's one-process-per-test runs Python only once.
class PyTorchParityTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const std::string python = TRAJPRED_PYTHON;
    if (python.empty() ||
        std::system((python + " -c 'import torch' > /dev/null 2>&1").c_str()) != 0) {
      skip_reason_ = "no Python interpreter with torch ('" + python + "')";
      return;
    }
    base_ =
        (std::filesystem::path(::testing::TempDir()) / absl::StrCat("trajpred_parity_", getpid()))
            .string();
    std::string archs;
    for (Architecture arch : kNeural) {
      const std::string name(ArchitectureName(arch));
      std::filesystem::create_directories(std::filesystem::path(base_) / name);
      if (!SaveModelFile(base_ + "/" + name + "/init.safetensors", InitParams(arch, 21), {}).ok()) {
        skip_reason_ = "cannot write to " + base_;  // turned into a failure in the test
        return;
      }
      archs += (archs.empty() ? "" : ",") + name;
    }
    for (const Dataset* d : {&data(), &masked_data()}) {
      std::ofstream out(base_ + (d == &data() ? "/batches.bin" : "/masked_batches.bin"),
                        std::ios::binary);
      for (int k = 0; k < kSteps; ++k) {
        out.write(reinterpret_cast<const char*>(d->scene(k * kBatch)),
                  sizeof(float) * kSceneFloats * kBatch);
        out.write(reinterpret_cast<const char*>(d->future(k * kBatch)),
                  sizeof(float) * kFutureFloats * kBatch);
      }
    }
    {
      std::ofstream out(base_ + "/masks.bin", std::ios::binary);
      for (SlotMask m : masks()) {
        const char bytes[2] = {static_cast<char>(m & 0xff), static_cast<char>(m >> 8)};
        out.write(bytes, 2);
      }
    }
    { std::ofstream(base_ + "/parity.py") << kScript; }
    const std::string cmd =
        absl::StrCat(python, " ", base_, "/parity.py ", TRAJPRED_SOURCE_DIR, "/tests/reference ",
                     base_, " ", archs, " ", kBatch, " ", kSteps);
    python_status_ = std::system(cmd.c_str());
  }
  static const Dataset& data() {
    static const Dataset* d = new Dataset(SyntheticDataset(kBatch * kSteps, 4, 0.0));
    return *d;
  }
  // Every count of empty neighbours, and the same pieces with NaN in the empty slots.
  static const std::vector<SlotMask>& masks() {
    static const auto* m = new std::vector<SlotMask>(testing::RandomMasks(kBatch * kSteps, 5));
    return *m;
  }
  static const Dataset& masked_data() {
    static const Dataset* d = [] {
      auto* masked = new Dataset(data());
      testing::FillEmptySlots(masked->scenes, masks(), std::nanf(""));
      return masked;
    }();
    return *d;
  }
  static std::string base_, skip_reason_;
  static int python_status_;
};
std::string PyTorchParityTest::base_, PyTorchParityTest::skip_reason_;
int PyTorchParityTest::python_status_ = -1;

// masks: null (every slot present) or one per piece of `data`; suffix names the Python run.
void ExpectParity(const std::string& base, Architecture arch, const Dataset& data,
                  const SlotMask* masks, const std::string& suffix) {
  const std::string name = absl::StrCat(ArchitectureName(arch), masks ? " with empty slots" : "");
  SCOPED_TRACE(name);
  const std::filesystem::path work =
      std::filesystem::path(base) / std::string(ArchitectureName(arch));
  const ModelParams<float> init = InitParams(arch, 21);
  auto masks_at = [&](int k) { return masks == nullptr ? nullptr : masks + k * kBatch; };

  // Loss and gradients of the first batch.
  TrainingWorkspace<float> ws;
  ModelParams<float> grads;
  const float loss =
      LossAndGradients<float>(init, data.scene(0), masks_at(0), data.future(0), kBatch, ws, &grads);
  absl::StatusOr<std::string> bytes =
      ReadFileBytes((work / ("grads" + suffix + ".safetensors")).string());
  ASSERT_TRUE(bytes.ok());
  absl::StatusOr<SafetensorsContents> torch_grads = ParseSafetensors(*bytes);
  ASSERT_TRUE(torch_grads.ok());
  const double torch_loss = std::stod(torch_grads->metadata.at("loss"));
  EXPECT_NEAR(loss, torch_loss, 1e-4 * torch_loss);
  const TensorMap ours = TensorsFromParams(grads);
  ASSERT_EQ(ours.size(), torch_grads->tensors.size());
  for (const auto& [tensor, theirs] : torch_grads->tensors) {
    ASSERT_TRUE(ours.count(tensor)) << tensor;
    const Diff d = Compare(ours.at(tensor), theirs);
    EXPECT_LT(d.max_rel, 1e-4) << name << " gradient " << tensor << ": max |diff| " << d.max_abs;
    std::printf("%s grad %-18s max|diff| %.3g  relative to max|grad| %.3g\n", name.c_str(),
                tensor.c_str(), d.max_abs, d.max_rel);
  }

  // 50 Adam steps, batch k on step k.
  ModelParams<float> params = init;
  Adam adam(params, AdamOptions{});
  for (int k = 0; k < kSteps; ++k) {
    LossAndGradients<float>(params, data.scene(k * kBatch), masks_at(k), data.future(k * kBatch),
                            kBatch, ws, &grads);
    adam.Step(params, grads);
  }
  bytes = ReadFileBytes((work / ("trained" + suffix + ".safetensors")).string());
  ASSERT_TRUE(bytes.ok());
  absl::StatusOr<SafetensorsContents> torch_trained = ParseSafetensors(*bytes);
  ASSERT_TRUE(torch_trained.ok());
  const TensorMap trained = TensorsFromParams(params);
  const TensorMap initial = TensorsFromParams(init);
  for (const auto& [tensor, theirs] : torch_trained->tensors) {
    const Diff d = Compare(trained.at(tensor), theirs);
    const Diff moved = Compare(trained.at(tensor), initial.at(tensor));
    // See docs/BENCHMARKS.md (Training): Adam's normalised step makes the weights' difference
    // a fraction of lr per step wherever float32 rounding flips a tiny gradient's sign.
    EXPECT_LT(d.max_abs, 1e-3) << name << " weights " << tensor;
    std::printf("%s after %d steps %-18s max|diff| %.3g  (moved up to %.3g)\n", name.c_str(),
                kSteps, tensor.c_str(), d.max_abs, moved.max_abs);
  }
}

TEST_F(PyTorchParityTest, LossGradientsAndFiftyAdamSteps) {
  if (!skip_reason_.empty()) GTEST_SKIP() << skip_reason_;
  ASSERT_EQ(python_status_, 0) << "the PyTorch side failed (see its output above)";
  for (Architecture arch : kNeural) {
    ExpectParity(base_, arch, data(), nullptr, "");
    ExpectParity(base_, arch, masked_data(), masks().data(), "_masked");
  }
}

}  // namespace
}  // namespace trajpred
