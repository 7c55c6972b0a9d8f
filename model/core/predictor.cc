#include "model/core/predictor.h"

#include <algorithm>
#include <limits>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace trajpred {

absl::Status CheckSlotMasks(absl::Span<const SlotMask> masks, absl::string_view what) {
  for (size_t i = 0; i < masks.size(); ++i) {
    if ((masks[i] & ~kAllSlots) != 0) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s %d: slot mask 0x%03x has bits beyond slot %d", what, i, masks[i], kSlots));
    }
    if (!SlotPresent(masks[i], kEgoSlot)) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s %d: slot %d (%s) is empty in slot mask 0x%03x; the ego slot is never empty", what, i,
          kEgoSlot + 1, SlotName(kEgoSlot), masks[i]));
    }
  }
  return absl::OkStatus();
}

absl::Status Predictor::Predict(absl::Span<const float> scenes, absl::Span<const SlotMask> masks,
                                absl::Span<float> futures) const {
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
  if (!masks.empty() && masks.size() != n) {
    return absl::InvalidArgumentError(
        absl::StrCat(masks.size(), " slot masks for ", n, " scenes (give one per scene, or none)"));
  }
  if (absl::Status s = CheckSlotMasks(masks); !s.ok()) return s;
  // Complete scenes take the unmasked path, so a mask of kAllSlots changes no result.
  const bool complete =
      std::all_of(masks.begin(), masks.end(), [](SlotMask m) { return m == kAllSlots; });
  if (n > 0) {
    PredictBatch(scenes.data(), complete ? nullptr : masks.data(), static_cast<int>(n),
                 futures.data());
  }
  return absl::OkStatus();
}

}  // namespace trajpred
