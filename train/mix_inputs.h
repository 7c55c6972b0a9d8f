// Weighted mixes of dataset files, as `trajpred train --mix` and `trajpred crossval --mix` take
// them: FILE:WEIGHT items, merged into one dataset (model/dataset/merge.h, the order kept), each
// epoch drawing from the inputs in proportion to the weights (MixedEpochOrder).
#ifndef TRAJPRED_TRAIN_MIX_INPUTS_H_
#define TRAJPRED_TRAIN_MIX_INPUTS_H_

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "model/dataset/dataset.h"

namespace trajpred {

struct MixInput {
  std::string path;
  double weight;
};

// The items of --mix (the flag is shared: `train` trains on the mix instead of --dataset,
// `crossval` adds it to every fold's training), parsed as ParseMix does.
absl::StatusOr<std::vector<MixInput>> MixFromFlag();

// FILE:WEIGHT items (the weight after the last colon, finite and ≥ 0, not all 0). `flag` names
// the flag in the error.
absl::StatusOr<std::vector<MixInput>> ParseMix(const std::vector<std::string>& items,
                                               const std::string& flag);

// A mix read from its files.
struct ReadMixResult {
  std::vector<Dataset> datasets;  // one per input, in order
  // Per input: path (as recorded), pieces_sha256, weight, train_pieces; what the weights file
  // or the cross-validation's JSON records of the mix.
  nlohmann::json record = nlohmann::json::array();
};
absl::StatusOr<ReadMixResult> ReadMixFiles(const std::vector<MixInput>& mix);

}  // namespace trajpred

#endif  // TRAJPRED_TRAIN_MIX_INPUTS_H_
