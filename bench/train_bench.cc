// Training speed: time per Adam step (forward, backward, update) of each architecture on a
// synthetic dataset of the paper's training-set size, single-threaded, extrapolated to an
// epoch and to the paper's 20 epochs. bench/train_bench.py runs it beside PyTorch on the same
// pieces (--dump writes them).
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "model/core/architecture.h"
#include "model/core/model_params.h"
#include "model/training/adam.h"
#include "model/training/model_gradients.h"
#include "model/training/synthetic_dataset.h"
#include "model/training/trainer.h"
#include "util/flags.h"

ABSL_FLAG(int32_t, pieces, 33705, "synthetic training pieces (the paper's training-set size)");
ABSL_FLAG(int32_t, batch, 8, "pieces per Adam step");
ABSL_FLAG(int32_t, batches, 1000, "Adam steps timed per architecture");
ABSL_FLAG(std::string, arch, "", "only this architecture (default: all four)");
ABSL_FLAG(std::string, dump, "",
          "write the synthetic pieces here (bench/train_bench.py reads them)");
ABSL_FLAG(bool, full_epoch, false, "time one whole epoch over --pieces instead of --batches steps");

namespace trajpred {
namespace {

int Run(int argc, char** argv) {
  ParseFlagsOrExit(argc, argv, "train_bench",
                   "usage: train_bench [flags]\nTime per Adam step of each architecture on "
                   "synthetic pieces (docs/BENCHMARKS.md, Training).");
  const int pieces = absl::GetFlag(FLAGS_pieces), batch = absl::GetFlag(FLAGS_batch),
            batches = absl::GetFlag(FLAGS_batches);
  const bool full_epoch = absl::GetFlag(FLAGS_full_epoch);
  const std::string only = absl::GetFlag(FLAGS_arch), dump = absl::GetFlag(FLAGS_dump);
  if (batch < 1) return UsageError("train_bench", "--batch must be at least 1");
  if (pieces < batch) return UsageError("train_bench", "--pieces must be at least --batch");
  if (batches < 1) return UsageError("train_bench", "--batches must be at least 1");
  const Dataset data = SyntheticDataset(pieces, 1, 0.0);
  if (!dump.empty()) {
    // pieces × 288 floats of scenes, then pieces × 20 floats of futures, little-endian.
    std::ofstream out(dump, std::ios::binary);
    out.write(reinterpret_cast<const char*>(data.scenes.data()),
              data.scenes.size() * sizeof(float));
    out.write(reinterpret_cast<const char*>(data.futures.data()),
              data.futures.size() * sizeof(float));
    if (!out) {
      std::fprintf(stderr, "train_bench: cannot write %s\n", dump.c_str());
      return 1;
    }
  }
  const int64_t per_epoch = (pieces + batch - 1) / batch;
  for (Architecture arch : AllArchitectures()) {
    if (!TraitsOf(arch).has_weights) continue;
    if (!only.empty() && only != ArchitectureName(arch)) continue;
    ModelParams<float> params = InitParams(arch, 1);
    ModelParams<float> grads;
    Adam adam(params, AdamOptions{});
    TrainingWorkspace<float> ws;
    const std::vector<size_t> order = EpochOrder(data.size(), 1, 1);
    std::vector<float> scenes(static_cast<size_t>(batch) * kSceneFloats);
    std::vector<float> futures(static_cast<size_t>(batch) * kFutureFloats);
    const int64_t timed = full_epoch ? per_epoch : std::min<int64_t>(batches, per_epoch);
    auto step = [&](int64_t b) {
      const size_t begin = static_cast<size_t>(b % per_epoch) * batch;
      const int n = static_cast<int>(std::min<size_t>(batch, data.size() - begin));
      for (int k = 0; k < n; ++k) {
        std::memcpy(scenes.data() + k * kSceneFloats, data.scene(order[begin + k]),
                    sizeof(float) * kSceneFloats);
        std::memcpy(futures.data() + k * kFutureFloats, data.future(order[begin + k]),
                    sizeof(float) * kFutureFloats);
      }
      LossAndGradients<float>(params, scenes.data(), futures.data(), n, ws, &grads);
      adam.Step(params, grads);
    };
    for (int64_t b = 0; b < 20; ++b) step(b);  // warm-up: workspace allocation, caches
    const auto start = std::chrono::steady_clock::now();
    for (int64_t b = 0; b < timed; ++b) step(b);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const double per_batch = seconds / static_cast<double>(timed);
    std::printf(
        "{\"impl\": \"trajpred\", \"arch\": \"%s\", \"batch\": %d, \"timed_batches\": %lld, "
        "\"ms_per_batch\": %.4f, \"epoch_s\": %.2f, \"twenty_epochs_s\": %.1f, "
        "\"extrapolated\": %s}\n",
        std::string(ArchitectureName(arch)).c_str(), batch, static_cast<long long>(timed),
        per_batch * 1e3, per_batch * per_epoch, per_batch * per_epoch * 20,
        timed == per_epoch ? "false" : "true");
    std::fflush(stdout);
  }
  return 0;
}

}  // namespace
}  // namespace trajpred

int main(int argc, char** argv) { return trajpred::Run(argc, argv); }
