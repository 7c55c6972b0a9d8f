// The range of ego motion a model was trained on, and whether a scene's ego is outside it.
//
// `trajpred train` records, in the weights' metadata under kTrainedRangeKey, the 0.5th and 99.5th
// percentiles over its fitted pieces of three quantities of the ego's 3 s history (each cheap,
// and each one a model extrapolates badly beyond): its longitudinal speed over the last second,
// its longitudinal acceleration (the last second's mean speed minus the first second's, over the
// 2 s between them) and its lateral speed over the last second. Percentiles rather than the
// extremes: the extremes are a handful of pieces (one vehicle's few seconds, or a tracking
// glitch) the model barely learnt from, and they widen with the dataset's size alone, where a
// percentile is a property of the distribution. On the NGSIM chunk's 30,663 pieces of lanes 1–5
// the ego speeds span 3.2–20.6 m/s and their 0.5th–99.5th percentiles 8.7–19.5 m/s. By
// construction 0.5% of the training pieces are outside on each side of each quantity.
//
// The server and `trajpred predict` check a scene's ego (its neighbours are not checked: a
// model's answer is the ego's future, and in a stream every vehicle is checked as the ego of its
// own scene). A model whose metadata has no range (weights written before it was recorded, or the
// built-in constant_velocity) flags nothing.
#ifndef TRAJPRED_MODEL_CORE_TRAINED_RANGE_H_
#define TRAJPRED_MODEL_CORE_TRAINED_RANGE_H_

#include <array>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/types/span.h"

namespace trajpred {

// The metadata key of the range: a JSON object, e.g. (the chunk's complete training pieces)
// {"quantiles":[0.005,0.995],"pieces":10143,"ego_speed_mps":[9.206,18.811],
//  "ego_acceleration_mps2":[-1.194,1.412],"ego_lateral_speed_mps":[-1.113,0.829]}.
inline constexpr char kTrainedRangeKey[] = "trained_range";

// The quantities, in the order of their bits in a RangeFlags mask (bit q = quantity q outside).
enum class RangeQuantity : int {
  kEgoSpeed = 0,
  kEgoAcceleration = 1,
  kEgoLateralSpeed = 2,
};
inline constexpr int kRangeQuantities = 3;

// "ego_speed_mps", "ego_acceleration_mps2", "ego_lateral_speed_mps": the JSON keys and the names
// the answers and warnings use.
absl::string_view RangeQuantityName(RangeQuantity q);

// Bit q set: quantity q of the scene is outside the trained range. 0: inside (or no range).
using RangeFlags = uint8_t;

// The 0.5th and 99.5th percentiles of the training pieces.
inline constexpr double kTrainedRangeLowQuantile = 0.005;
inline constexpr double kTrainedRangeHighQuantile = 0.995;

struct TrainedRange {
  int64_t pieces = 0;  // how many pieces it was measured on
  std::array<double, kRangeQuantities> low{};
  std::array<double, kRangeQuantities> high{};
};

// The quantities of one scene's ego (kSceneFloats, ego-centred feet, the ego's slot present),
// in metres and seconds, indexed by RangeQuantity.
std::array<double, kRangeQuantities> EgoMotionOf(const float* scene);

// The range of the scenes `indices` of `scenes` (kSceneFloats each): the percentiles of each
// quantity, interpolated linearly between order statistics. nullopt when `indices` is empty.
std::optional<TrainedRange> MeasureTrainedRange(const float* scenes,
                                                absl::Span<const size_t> indices);

// kTrainedRangeKey's value for `range`: compact JSON, values rounded to 0.001.
std::string TrainedRangeJson(const TrainedRange& range);

// The range in a model's metadata: nullopt without kTrainedRangeKey; InvalidArgument naming the
// key when its value is not such an object (each quantity a [low, high] pair of finite numbers,
// low ≤ high). Keys it does not know are ignored, so that a range with more quantities still
// loads.
absl::StatusOr<std::optional<TrainedRange>> TrainedRangeOf(
    const std::map<std::string, std::string>& metadata);

// Which quantities of `scene`'s ego are outside `range`.
RangeFlags CheckTrainedRange(const TrainedRange& range, const float* scene);

// One quantity outside: what the answers and warnings report.
struct RangeExcess {
  RangeQuantity quantity;
  double value;  // the scene's
  double low;    // the trained range
  double high;
};

// The quantities of `flags`, with `scene`'s values, in quantity order.
std::vector<RangeExcess> RangeExcesses(const TrainedRange& range, const float* scene,
                                       RangeFlags flags);

// "ego_speed_mps 23.10 is outside the trained range [9.21, 18.81]".
std::string DescribeExcess(const RangeExcess& excess);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_CORE_TRAINED_RANGE_H_
