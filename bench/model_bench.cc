// Speed of the model core on one thread: single-scene latency and batched throughput for every
// architecture (docs/BENCHMARKS.md, "Model core"; bench/run_model_bench.py runs PyTorch beside it).
//
//   model_bench [--trajpred_inputs=DIR] [Google Benchmark flags]
//
// With --trajpred_inputs, DIR/ARCH.default.safetensors and DIR/ARCH.scenes.f32 (written by
// tests/reference/make_parity_case.py torch-models) are used, so that PyTorch runs on the same
// weights and scenes; without it, PyTorch-default random weights and the canary scene with noise.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "benchmark/benchmark.h"
#include "model/core/architecture.h"
#include "model/core/model_params.h"
#include "model/core/predictor.h"
#include "model/weights/model_file.h"
#include "util/flags.h"

ABSL_FLAG(std::string, trajpred_inputs, "",
          "folder of <arch>.default.safetensors and <arch>.scenes.f32 written by "
          "bench/run_model_bench.py (default: weights from InitParams and generated scenes)");

namespace trajpred {
namespace {

constexpr int kPoolScenes = 1024;  // distinct scenes; batches cycle through them.

struct Inputs {
  std::shared_ptr<const Predictor> predictor;
  std::vector<float> scenes;  // kPoolScenes scenes
};

std::string InputsDir() { return absl::GetFlag(FLAGS_trajpred_inputs); }

[[noreturn]] void Die(const std::string& message) {
  std::fprintf(stderr, "model_bench: %s\n", message.c_str());
  std::exit(1);
}

std::vector<float> PoolFromFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const size_t n = bytes.size() / (kSceneFloats * sizeof(float));
  if (n == 0 || bytes.size() != n * kSceneFloats * sizeof(float)) {
    Die(absl::StrCat(path, ": not a whole number of scenes (", bytes.size(), " bytes)"));
  }
  std::vector<float> scenes(static_cast<size_t>(kPoolScenes) * kSceneFloats);
  for (int s = 0; s < kPoolScenes; ++s) {  // repeats the file's scenes if it has fewer
    std::memcpy(scenes.data() + s * kSceneFloats,
                bytes.data() + (s % n) * kSceneFloats * sizeof(float),
                kSceneFloats * sizeof(float));
  }
  return scenes;
}

std::vector<float> CanaryPool() {
  const std::vector<float> canary = CanaryScene();
  std::mt19937 rng(1);
  std::normal_distribution<float> noise(0.0f, 0.5f);
  std::vector<float> scenes;
  for (int s = 0; s < kPoolScenes; ++s) {
    for (float v : canary) scenes.push_back(v + noise(rng));
  }
  return scenes;
}

const Inputs& InputsFor(Architecture arch) {
  static std::map<Architecture, Inputs> cache;
  auto it = cache.find(arch);
  if (it != cache.end()) return it->second;
  Inputs inputs;
  const std::string name(ArchitectureName(arch));
  if (InputsDir().empty()) {
    inputs.predictor = MakePredictor(InitParams(arch, 1));
    inputs.scenes = CanaryPool();
  } else {
    absl::StatusOr<LoadedModel> model =
        LoadModelFile(absl::StrCat(InputsDir(), "/", name, ".default.safetensors"));
    if (!model.ok()) Die(std::string(model.status().message()));
    inputs.predictor = model->predictor;
    inputs.scenes = PoolFromFile(absl::StrCat(InputsDir(), "/", name, ".scenes.f32"));
  }
  return cache.emplace(arch, std::move(inputs)).first->second;
}

// One scene per call; besides the mean, the median and 99th percentile of the calls.
void BM_SingleScene(benchmark::State& state, Architecture arch) {
  const Inputs& in = InputsFor(arch);
  std::vector<float> future(kFutureFloats);
  std::vector<double> micros;
  micros.reserve(1 << 20);
  size_t next = 0;
  for (auto _ : state) {
    absl::Span<const float> scene(in.scenes.data() + next * kSceneFloats, kSceneFloats);
    const auto start = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(in.predictor->Predict(scene, absl::MakeSpan(future)));
    const auto end = std::chrono::steady_clock::now();
    benchmark::ClobberMemory();
    if (micros.size() < micros.capacity()) {
      micros.push_back(std::chrono::duration<double, std::micro>(end - start).count());
    }
    next = (next + 1) % kPoolScenes;
  }
  std::sort(micros.begin(), micros.end());
  if (!micros.empty()) {
    state.counters["p50_us"] = micros[micros.size() / 2];
    state.counters["p99_us"] = micros[micros.size() * 99 / 100];
  }
  state.SetItemsProcessed(state.iterations());
}

// `batch` scenes per call, as matrix–matrix products; items_per_second is scenes/s.
void BM_Batch(benchmark::State& state, Architecture arch) {
  const Inputs& in = InputsFor(arch);
  const int batch = static_cast<int>(state.range(0));
  std::vector<float> futures(static_cast<size_t>(batch) * kFutureFloats);
  int next = 0;
  for (auto _ : state) {
    // Consecutive scenes of the pool, starting where the last call stopped (wrapping whole).
    if (next + batch > kPoolScenes) next = 0;
    absl::Span<const float> scenes(in.scenes.data() + static_cast<size_t>(next) * kSceneFloats,
                                   static_cast<size_t>(batch) * kSceneFloats);
    benchmark::DoNotOptimize(in.predictor->Predict(scenes, absl::MakeSpan(futures)));
    benchmark::ClobberMemory();
    next += batch;
  }
  state.SetItemsProcessed(state.iterations() * batch);
}

void RegisterAll() {
  for (Architecture arch : AllArchitectures()) {
    const std::string name(ArchitectureName(arch));
    benchmark::RegisterBenchmark(("single/" + name).c_str(), BM_SingleScene, arch)
        ->Unit(benchmark::kMicrosecond);
    benchmark::RegisterBenchmark(("batch/" + name).c_str(), BM_Batch, arch)
        ->Arg(1)
        ->Arg(8)
        ->Arg(64)
        ->Arg(256)
        ->Arg(1024)
        ->Unit(benchmark::kMicrosecond);
  }
}

}  // namespace
}  // namespace trajpred

int main(int argc, char** argv) {
  // Google Benchmark takes its --benchmark_* flags first; the rest are ours.
  benchmark::Initialize(&argc, argv);
  trajpred::ParseFlagsOrExit(argc, argv, "model_bench",
                             "usage: model_bench [--benchmark_* flags] [flags]\nThe model core's "
                             "forward pass per architecture (docs/BENCHMARKS.md, Model core).");
  trajpred::RegisterAll();
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
