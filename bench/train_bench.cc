// Training speed: time per Adam step (forward, backward, update) of each architecture on a
// synthetic dataset of the paper's training-set size, single-threaded, extrapolated to an
// epoch and to the paper's 20 epochs. bench/train_bench.py runs it beside PyTorch on the same
// pieces (--dump writes them).
//
//   train_bench [--pieces 33705] [--batch 8] [--batches 1000] [--arch NAME] [--dump FILE]
//               [--full-epoch]
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "model/core/architecture.h"
#include "model/core/model_params.h"
#include "model/training/adam.h"
#include "model/training/model_gradients.h"
#include "model/training/synthetic_dataset.h"
#include "model/training/trainer.h"

namespace trajpred {
namespace {

int Run(int argc, char** argv) {
  int pieces = 33705, batch = 8, batches = 1000;
  bool full_epoch = false;
  std::string only, dump;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "train_bench: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--pieces")
      pieces = std::atoi(value().c_str());
    else if (a == "--batch")
      batch = std::atoi(value().c_str());
    else if (a == "--batches")
      batches = std::atoi(value().c_str());
    else if (a == "--arch")
      only = value();
    else if (a == "--dump")
      dump = value();
    else if (a == "--full-epoch")
      full_epoch = true;
    else {
      std::fprintf(stderr, "train_bench: unknown flag %s\n", a.c_str());
      return 2;
    }
  }
  if (pieces < batch || batch < 1 || batches < 1) {
    std::fprintf(stderr, "train_bench: need pieces ≥ batch ≥ 1 and batches ≥ 1\n");
    return 2;
  }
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
