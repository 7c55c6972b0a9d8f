#include "model/core/predictor.h"

#include <limits>

#include "absl/strings/str_cat.h"

namespace trajpred {

absl::Status Predictor::Predict(absl::Span<const float> scenes, absl::Span<float> futures) const {
  if (scenes.size() % kSceneFloats != 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("scenes hold ", scenes.size(), " floats, not a multiple of ", kSceneFloats));
  }
  const size_t n = scenes.size() / kSceneFloats;
  if (futures.size() != n * kFutureFloats) {
    return absl::InvalidArgumentError(absl::StrCat("futures hold ", futures.size(),
                                                   " floats, expected ", n * kFutureFloats, " for ",
                                                   n, " scenes"));
  }
  if (n > static_cast<size_t>(std::numeric_limits<int>::max() / kSceneFloats)) {
    return absl::InvalidArgumentError(absl::StrCat(n, " scenes is more than one call takes"));
  }
  if (n > 0) PredictBatch(scenes.data(), static_cast<int>(n), futures.data());
  return absl::OkStatus();
}

}  // namespace trajpred
