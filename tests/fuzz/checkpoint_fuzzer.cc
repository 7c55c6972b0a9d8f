// The training checkpoint reader on arbitrary bytes. The first byte chooses the architecture the
// checkpoint must match (constant_velocity has no tensors, so its checkpoints are small enough
// for the fuzzer to reach the run metadata and the history); the rest is the file.
#include <cmath>

#include "model/core/architecture.h"
#include "model/training/checkpoint.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace trajpred;
  if (size == 0) return 0;
  static const std::vector<ModelParams<float>>* const kLike = [] {
    auto* like = new std::vector<ModelParams<float>>;
    for (Architecture arch : AllArchitectures()) like->push_back(InitParams(arch, 1));
    return like;
  }();
  static fuzz::MemFile* const file = new fuzz::MemFile;
  const ModelParams<float>& like = (*kLike)[data[0] % kLike->size()];
  file->Write(fuzz::AsBytes(data + 1, size - 1));

  absl::StatusOr<Checkpoint> checkpoint = LoadCheckpoint(file->path(), like);
  if (!checkpoint.ok()) {
    FUZZ_CHECK(!checkpoint.status().message().empty(), "an error without a message");
    return 0;
  }
  FUZZ_CHECK(checkpoint->params.arch == like.arch && checkpoint->adam_m.arch == like.arch &&
                 checkpoint->adam_v.arch == like.arch,
             "a checkpoint of another architecture");
  FUZZ_CHECK(checkpoint->adam_steps >= 0, "negative adam_steps");
  for (const char* key : {"kind", "adam_steps", "history"}) {
    FUZZ_CHECK(!checkpoint->run.contains(key), "'", key, "' left in the run metadata");
  }
  return 0;
}
