// Speed of the model core on one thread: single-scene latency and batched throughput for every
// architecture and forward path (docs/BENCHMARKS.md, "Model core"; bench/run_model_bench.py
// runs PyTorch beside it).
//
//   model_bench [--trajpred_inputs=DIR] [--trajpred_kernels=LIST] [Google Benchmark flags]
//
// Benchmarks are named single/ARCH/PATH and batch/ARCH/PATH/BATCH, PATH being one of the
// packed kernels' instruction sets (baseline, avx2, avx512: those this CPU has), `bf16` (the
// bf16 kernel, Precision::kBf16, where the CPU has AVX512_BF16) or `layer`, the Eigen layer
// code the kernels replaced (constant_velocity, which has neither, is path `any`).
// The set the server would use is the context entry trajpred_isa. For the architectures that
// read neighbours, empty/single/ARCH/PATH/K and empty/batch/ARCH/PATH/K time the same with K
// (0–8) empty neighbour slots in every scene (a batch of 256; kEmptyingOrder says which).
//
// With --trajpred_inputs, DIR/ARCH.default.safetensors and DIR/ARCH.scenes.f32 (written by
// tests/reference/make_parity_case.py torch-models) are used, so that PyTorch runs on the same
// weights and scenes; without it, PyTorch-default random weights and the canary scene with noise.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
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
#include "model/kernels/isa.h"
#include "model/weights/model_file.h"
#include "model/weights/safetensors.h"
#include "util/file_io.h"
#include "util/flags.h"

ABSL_FLAG(std::string, trajpred_inputs, "",
          "folder of <arch>.default.safetensors and <arch>.scenes.f32 written by "
          "bench/run_model_bench.py (default: weights from InitParams and generated scenes)");
ABSL_FLAG(std::vector<std::string>, trajpred_kernels, {"all"},
          "forward paths to measure: baseline, avx2, avx512 (the packed kernels of that "
          "instruction set), bf16 (the bf16 kernel), selected (the set this process would serve "
          "with), layer (the Eigen layer code), or all (layer, every set this CPU has and bf16 "
          "if it has AVX512_BF16)");

namespace trajpred {
namespace {

constexpr int kPoolScenes = 1024;  // distinct scenes; batches cycle through them.
constexpr int kEmptySlotsBatch = 256;

// The first K of these slots are empty in the empty/ benchmarks: the left lane, then the right
// lane, then the own lane's following and preceding vehicles (the whole left lane is the most
// common gap on the US-101 chunk, next to the median).
constexpr int kEmptyingOrder[kSlots - 1] = {0, 1, 2, 6, 7, 8, 3, 5};

SlotMask WithEmptySlots(int k) {
  SlotMask mask = kAllSlots;
  for (int i = 0; i < k; ++i) mask &= static_cast<SlotMask>(~SlotBit(kEmptyingOrder[i]));
  return mask;
}

struct Inputs {
  ModelParams<float> params;
  std::vector<float> scenes;  // kPoolScenes scenes
};

// A forward path: the packed kernels of one instruction set or of bf16, or the layer code.
struct Path {
  std::string name;
  bool layer = false;
  Isa isa = Isa::kBaseline;
  Precision precision = Precision::kFp32;
};

std::string InputsDir() { return absl::GetFlag(FLAGS_trajpred_inputs); }

[[noreturn]] void Die(const std::string& message) {
  std::fprintf(stderr, "model_bench: %s\n", message.c_str());
  std::exit(1);
}

std::vector<float> PoolFromFile(const std::string& path) {
  // More scenes than the pool holds would never be used.
  absl::StatusOr<std::string> read =
      ReadFileBytes(path, int64_t{kPoolScenes} * kSceneFloats * sizeof(float));
  if (!read.ok()) Die(std::string(read.status().message()));
  const std::string& bytes = *read;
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

ModelParams<float> ParamsFromFile(const std::string& path, Architecture arch) {
  absl::StatusOr<std::string> bytes = ReadFileBytes(path);
  if (!bytes.ok()) Die(std::string(bytes.status().message()));
  absl::StatusOr<SafetensorsContents> contents = ParseSafetensors(*bytes);
  if (!contents.ok()) Die(absl::StrCat(path, ": ", contents.status().message()));
  absl::StatusOr<ModelParams<float>> params = ParamsFromTensors(arch, contents->tensors);
  if (!params.ok()) Die(absl::StrCat(path, ": ", params.status().message()));
  return *std::move(params);
}

const Inputs& InputsFor(Architecture arch) {
  static std::map<Architecture, Inputs> cache;
  auto it = cache.find(arch);
  if (it != cache.end()) return it->second;
  Inputs inputs;
  const std::string name(ArchitectureName(arch));
  if (InputsDir().empty()) {
    inputs.params = InitParams(arch, 1);
    inputs.scenes = CanaryPool();
  } else {
    inputs.params =
        ParamsFromFile(absl::StrCat(InputsDir(), "/", name, ".default.safetensors"), arch);
    inputs.scenes = PoolFromFile(absl::StrCat(InputsDir(), "/", name, ".scenes.f32"));
  }
  return cache.emplace(arch, std::move(inputs)).first->second;
}

std::shared_ptr<const Predictor> PredictorFor(Architecture arch, const Path& path) {
  const ModelParams<float>& params = InputsFor(arch).params;
  if (path.layer) return MakeLayerPredictor(params);
  if (path.precision == Precision::kBf16) {
    absl::StatusOr<std::unique_ptr<Predictor>> bf16 = MakePredictorIn(params, path.precision);
    if (!bf16.ok()) Die(std::string(bf16.status().message()));
    return *std::move(bf16);
  }
  return MakePredictor(params, path.isa);
}

// The paths --trajpred_kernels names, in its order; unknown names and sets this CPU lacks exit.
std::vector<Path> SelectedPaths() {
  std::vector<Path> paths;
  const auto add_isa = [&](Isa isa) {
    if (!IsaSupported(isa)) Die(absl::StrCat("--trajpred_kernels: this CPU has no ", IsaName(isa)));
    paths.push_back({std::string(IsaName(isa)), false, isa});
  };
  const auto add_bf16 = [&] {
    if (!PrecisionSupported(Precision::kBf16)) {
      Die("--trajpred_kernels: this CPU has no AVX512_BF16 (bf16)");
    }
    paths.push_back({"bf16", false, Isa::kAvx512, Precision::kBf16});
  };
  for (const std::string& name : absl::GetFlag(FLAGS_trajpred_kernels)) {
    if (name == "all") {
      paths.push_back({"layer", true, Isa::kBaseline});
      for (Isa isa : kAllIsas) {
        if (IsaSupported(isa)) add_isa(isa);
      }
      if (PrecisionSupported(Precision::kBf16)) add_bf16();
    } else if (name == "bf16") {
      add_bf16();
    } else if (name == "layer") {
      paths.push_back({"layer", true, Isa::kBaseline});
    } else if (name == "selected") {
      add_isa(SelectedIsa());
    } else {
      bool known = false;
      for (Isa isa : kAllIsas) {
        if (name == IsaName(isa)) {
          add_isa(isa);
          known = true;
        }
      }
      if (!known) {
        Die(absl::StrCat("--trajpred_kernels: '", name,
                         "' is not baseline, avx2, avx512, bf16, selected, layer or all"));
      }
    }
  }
  return paths;
}

// One scene per call; besides the mean, the median and 99th percentile of the calls. With
// `empty_slots` ≥ 0, the scene has that many empty neighbour slots (WithEmptySlots).
void BM_SingleScene(benchmark::State& state, Architecture arch, const Path& path, int empty_slots) {
  const Inputs& in = InputsFor(arch);
  const std::shared_ptr<const Predictor> predictor = PredictorFor(arch, path);
  const std::vector<SlotMask> mask(empty_slots < 0 ? 0 : 1, WithEmptySlots(empty_slots));
  std::vector<float> future(kFutureFloats);
  std::vector<double> micros;
  micros.reserve(1 << 20);
  size_t next = 0;
  for (auto _ : state) {
    absl::Span<const float> scene(in.scenes.data() + next * kSceneFloats, kSceneFloats);
    const auto start = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(predictor->Predict(scene, mask, absl::MakeSpan(future)));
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

// `batch` scenes per call, as matrix–matrix products; items_per_second is scenes/s. With
// `empty_slots` ≥ 0, every scene has that many empty neighbour slots (WithEmptySlots).
void BM_Batch(benchmark::State& state, Architecture arch, const Path& path, int batch,
              int empty_slots) {
  const Inputs& in = InputsFor(arch);
  const std::shared_ptr<const Predictor> predictor = PredictorFor(arch, path);
  const std::vector<SlotMask> masks(empty_slots < 0 ? 0 : batch, WithEmptySlots(empty_slots));
  std::vector<float> futures(static_cast<size_t>(batch) * kFutureFloats);
  int next = 0;
  for (auto _ : state) {
    // Consecutive scenes of the pool, starting where the last call stopped (wrapping whole).
    if (next + batch > kPoolScenes) next = 0;
    absl::Span<const float> scenes(in.scenes.data() + static_cast<size_t>(next) * kSceneFloats,
                                   static_cast<size_t>(batch) * kSceneFloats);
    benchmark::DoNotOptimize(predictor->Predict(scenes, masks, absl::MakeSpan(futures)));
    benchmark::ClobberMemory();
    next += batch;
  }
  state.SetItemsProcessed(state.iterations() * batch);
}

void RegisterAll() {
  const std::vector<Path> paths = SelectedPaths();
  for (Architecture arch : AllArchitectures()) {
    const std::string name(ArchitectureName(arch));
    for (const Path& path : paths) {
      // constant_velocity has no weights and no kernels: it is measured once, as path "any".
      const bool weights = TraitsOf(arch).has_weights;
      if (!weights && &path != &paths.front()) continue;
      const std::string suffix = "/" + (weights ? path.name : std::string("any"));
      benchmark::RegisterBenchmark(("single/" + name + suffix).c_str(), BM_SingleScene, arch, path,
                                   -1)
          ->Unit(benchmark::kMicrosecond);
      for (int batch : {1, 8, 64, 256, 1024}) {
        benchmark::RegisterBenchmark(
            ("batch/" + name + suffix + "/" + std::to_string(batch)).c_str(), BM_Batch, arch, path,
            batch, -1)
            ->Unit(benchmark::kMicrosecond);
      }
    }
  }
  for (Architecture arch : AllArchitectures()) {
    if (!TraitsOf(arch).encodes_all_slots) continue;  // the others read the ego alone
    const std::string name(ArchitectureName(arch));
    for (const Path& path : paths) {
      for (int k = 0; k < kSlots; ++k) {
        const std::string suffix = "/" + name + "/" + path.name + "/" + std::to_string(k);
        benchmark::RegisterBenchmark(("empty/single" + suffix).c_str(), BM_SingleScene, arch, path,
                                     k)
            ->Unit(benchmark::kMicrosecond);
        benchmark::RegisterBenchmark(("empty/batch" + suffix).c_str(), BM_Batch, arch, path,
                                     kEmptySlotsBatch, k)
            ->Unit(benchmark::kMicrosecond);
      }
    }
  }
}

}  // namespace
}  // namespace trajpred

int main(int argc, char** argv) {
  constexpr char kUsage[] =
      "usage: model_bench [--benchmark_* flags] [flags]\nThe model core's forward pass per "
      "architecture (docs/BENCHMARKS.md, Model core).";
  // Google Benchmark would answer --help with its flags alone; --version is ours.
  trajpred::AnswerHelpOrVersion(argc, argv, "model_bench", kUsage, benchmark::PrintDefaultHelp);
  // Google Benchmark takes its --benchmark_* flags first; the rest are ours.
  benchmark::Initialize(&argc, argv);
  trajpred::ParseFlagsOrExit(argc, argv, "model_bench", kUsage);
  benchmark::AddCustomContext("trajpred_isa",
                              std::string(trajpred::IsaName(trajpred::SelectedIsa())));
  trajpred::RegisterAll();
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
