// The safetensors reader and the model-file checks on arbitrary bytes. A file the reader
// accepts must survive the writer (what SerializeSafetensors makes of it reads back bit for bit),
// and a model file that passes its checks must predict finite futures for the canary scene.
// The reader runs a second time with header bounds small enough for the fuzzer's inputs to
// reach: the bounds are then the only reason for it to answer differently.
#include <cmath>
#include <cstring>

#include "absl/strings/match.h"
#include "absl/types/span.h"
#include "model/weights/model_file.h"
#include "model/weights/safetensors.h"
#include "tests/fuzz/fuzz_util.h"

namespace trajpred {
namespace {

void CheckSameContents(const SafetensorsContents& a, const SafetensorsContents& b) {
  FUZZ_CHECK(a.metadata == b.metadata, "metadata changed in the round trip");
  FUZZ_CHECK(a.tensors.size() == b.tensors.size(), a.tensors.size(), " tensors became ",
             b.tensors.size());
  for (const auto& [name, tensor] : a.tensors) {
    auto it = b.tensors.find(name);
    FUZZ_CHECK(it != b.tensors.end(), "tensor '", name, "' lost in the round trip");
    FUZZ_CHECK(it->second.shape == tensor.shape, "tensor '", name, "' changed shape");
    FUZZ_CHECK(it->second.data.size() == tensor.data.size(), "tensor '", name, "' changed size");
    FUZZ_CHECK(tensor.data.empty() || std::memcmp(it->second.data.data(), tensor.data.data(),
                                                  tensor.data.size() * sizeof(float)) == 0,
               "tensor '", name, "' changed values");
  }
}

}  // namespace
}  // namespace trajpred

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace trajpred;
  const absl::string_view bytes = fuzz::AsBytes(data, size);

  absl::StatusOr<SafetensorsContents> contents = ParseSafetensors(bytes);
  constexpr SafetensorsLimits kSmall = {.max_header_bytes = 512, .max_header_values = 48};
  absl::StatusOr<SafetensorsContents> small = ParseSafetensors(bytes, kSmall);
  if (small.ok()) {
    FUZZ_CHECK(contents.ok(), "refused under the default bounds but not the small ones: ",
               contents.status().ToString());
    CheckSameContents(*contents, *small);
  } else if (contents.ok()) {
    const absl::string_view why = small.status().message();
    FUZZ_CHECK(absl::StrContains(why, "exceeds the limit of 512 bytes") ||
                   absl::StrContains(why, "more than 48 JSON values"),
               "an accepted file refused under the small bounds for another reason: ", why);
  }
  if (contents.ok()) {
    absl::StatusOr<SafetensorsContents> again = ParseSafetensors(SerializeSafetensors(*contents));
    FUZZ_CHECK(again.ok(), "the writer's file is refused: ", again.status().ToString());
    CheckSameContents(*contents, *again);
  } else {
    FUZZ_CHECK(!contents.status().message().empty(), "an error without a message");
  }

  absl::StatusOr<LoadedModel> model = LoadModelFromBytes(bytes);
  if (!model.ok()) return 0;
  FUZZ_CHECK(contents.ok(), "a model file the safetensors reader refuses was loaded");
  FUZZ_CHECK(model->predictor->architecture() == model->architecture, "architecture mismatch");
  const std::vector<float> scene = CanaryScene();
  std::vector<float> future(kFutureFloats);
  const absl::Status s = model->predictor->Predict(scene, absl::MakeSpan(future));
  FUZZ_CHECK(s.ok(), s.ToString());
  for (float v : future) FUZZ_CHECK(std::isfinite(v), "a loaded model predicts ", v);
  return 0;
}
