// Which egos a model saw in training, recorded in its weights' metadata by `trajpred train` so
// that `evaluate` and `plot` can tell when they are asked to judge it on vehicles it was
// trained on. An ego is (its source file's SHA-256, period, vehicle id): the same vehicle in
// the same recording, whatever dataset file its pieces were written to.
#ifndef TRAJPRED_TRAIN_IN_SAMPLE_H_
#define TRAJPRED_TRAIN_IN_SAMPLE_H_

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "model/dataset/dataset.h"

namespace trajpred {

// The metadata key of the record.
inline constexpr char kTrainingEgosKey[] = "training_egos";

// The egos of the pieces `indices` as compact JSON: {"<source sha256>": {"<period>":
// "ids as ranges, e.g. 3-7,9"}}. A source without a SHA-256 is keyed by its path.
std::string TrainingEgosRecord(const Dataset& data, const std::vector<size_t>& indices);

// How many of the pieces `indices` have an ego the weights were trained on, by their record;
// for weights written before it was recorded, by the training split of `data` when the weights
// record `data` itself as their dataset (its SHA-256); otherwise nullopt: it cannot be told.
// InvalidArgument when the record does not parse.
absl::StatusOr<std::optional<size_t>> CountInSample(
    const std::map<std::string, std::string>& metadata, const Dataset& data,
    const std::vector<size_t>& indices);

// What `evaluate` and `plot` print on stderr about one weights file: a warning naming the count
// when some of the `total` pieces (`what`: "test pieces", "plotted pieces") are in-sample, a
// note when it cannot be told, nothing when none is.
std::string InSampleMessage(const std::string& weights, const std::optional<size_t>& in_sample,
                            size_t total, const std::string& what);

}  // namespace trajpred

#endif  // TRAJPRED_TRAIN_IN_SAMPLE_H_
