// In-process test support: model files on disk and the canary answer of each version.
#ifndef TRAJPRED_TESTS_SERVER_TEST_MODELS_H_
#define TRAJPRED_TESTS_SERVER_TEST_MODELS_H_

#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "model/core/model_params.h"
#include "model/weights/model_file.h"

namespace trajpred::testing {

// A fresh directory under the system's temporary directory.
inline std::string MakeTempDir(const std::string& name) {
  static std::atomic<int> counter{0};
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() /
      ("trajpred_" + name + "_" + std::to_string(getpid()) + "_" + std::to_string(counter++));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

// The bytes of a servable model file with PyTorch-default weights for `seed`.
inline std::string ModelBytes(Architecture arch, uint64_t seed) {
  return SerializeModel(InitParams(arch, seed), {{"seed", std::to_string(seed)}});
}

// Writes `bytes` to `path` (a plain truncating write).
inline void WriteFile(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  ASSERT_TRUE(out.good()) << path;
}

// A cnn_lstm file whose first encoder weight is NaN: it must be refused.
inline std::string NanModelBytes(uint64_t seed) {
  ModelParams<float> poisoned = InitParams(Architecture::kCnnLstm, seed);
  poisoned.emb.weight(0, 0) = std::nanf("");
  return SerializeModel(poisoned, {{"seed", std::to_string(seed)}});
}

// The canary scene's future for a model file's bytes.
inline std::vector<float> CanaryFuture(const LoadedModel& model) {
  std::vector<float> future(kFutureFloats);
  (void)model.predictor->Predict(CanaryScene(), absl::MakeSpan(future));
  return future;
}

}  // namespace trajpred::testing

#endif  // TRAJPRED_TESTS_SERVER_TEST_MODELS_H_
