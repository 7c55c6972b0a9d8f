#include "train/mix_inputs.h"

#include <cmath>

#include "absl/flags/flag.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "model/dataset/dataset_file.h"
#include "model/dataset/provenance.h"
#include "model/training/evaluation.h"

ABSL_FLAG(std::vector<std::string>, mix, {},
          "FILE:WEIGHT,...: dataset files to train on, each epoch's pieces drawn from their "
          "training pieces in proportion to the weights (train: instead of --dataset, merged as "
          "`trajpred merge` does; crossval: beside the dataset's training folds, whose weight is "
          "--dataset_weight, in every fold and never tested)");

namespace trajpred {

absl::StatusOr<std::vector<MixInput>> MixFromFlag() {
  return ParseMix(absl::GetFlag(FLAGS_mix), "mix");
}

absl::StatusOr<std::vector<MixInput>> ParseMix(const std::vector<std::string>& items,
                                               const std::string& flag) {
  std::vector<MixInput> out;
  for (const std::string& item : items) {
    const size_t colon = item.rfind(':');
    double weight = 0;
    if (colon == std::string::npos || colon == 0 ||
        !absl::SimpleAtod(item.substr(colon + 1), &weight) || !std::isfinite(weight) ||
        weight < 0) {
      return absl::InvalidArgumentError(
          absl::StrCat("--", flag, " wants FILE:WEIGHT with WEIGHT ≥ 0, got '", item, "'"));
    }
    out.push_back({item.substr(0, colon), weight});
  }
  double sum = 0;
  for (const MixInput& m : out) sum += m.weight;
  if (!out.empty() && !(sum > 0)) {
    return absl::InvalidArgumentError(absl::StrCat("--", flag, ": the weights must not all be 0"));
  }
  return out;
}

absl::StatusOr<ReadMixResult> ReadMixFiles(const std::vector<MixInput>& mix) {
  ReadMixResult out;
  out.datasets.reserve(mix.size());
  for (const MixInput& m : mix) {
    absl::StatusOr<Dataset> d = ReadDatasetFile(m.path);
    if (!d.ok()) return d.status();
    out.record.push_back({{"path", RecordedPath(m.path)},
                          {"pieces_sha256", DatasetSha256(*d)},
                          {"weight", m.weight},
                          {"train_pieces", PiecesOf(*d, Split::kTrain).size()}});
    out.datasets.push_back(*std::move(d));
  }
  return out;
}

}  // namespace trajpred
