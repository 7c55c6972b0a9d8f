// Mixing datasets (`trajpred merge`): the pieces of several datasets in one, each piece keeping
// its side of its own input's split. A model trained on the result has seen only the inputs'
// training pieces, so evaluating it on one input judges that input's own held-out pieces (the
// in-sample guard agrees: weights record their training egos by source). This is how a mix of
// sources is built when they need different `trajpred dataset` options.
//
// Sources are listed once (by SHA-256, by path when it has none) and the pieces' source indices
// renumbered. The options record the merge: "builder" "trajpred merge", "inputs" (the inputs'
// paths as given, comma-separated), "inputs_pieces_sha256" (their identities, see provenance.h),
// "speed_m_s" (the band, when given), and each input's own options as "input<k>.<option>"
// (k from 1).
#ifndef TRAJPRED_MODEL_DATASET_MERGE_H_
#define TRAJPRED_MODEL_DATASET_MERGE_H_

#include <optional>
#include <string>

#include "absl/types/span.h"
#include "model/dataset/dataset.h"
#include "model/dataset/piece_statistics.h"

namespace trajpred {

struct MergeInput {
  std::string path;  // as recorded in the options (RecordedPath of the file)
  const Dataset* dataset;
};

struct MergeOptions {
  // Keeps only the pieces whose ego speed (EgoSpeedMs) lies in the band.
  std::optional<SpeedBand> speed;
};

// The inputs' pieces in order (inputs first to last, each input's pieces in its order). The
// inputs must be consistent, as ReadDatasetFile returns them.
Dataset MergeDatasets(absl::Span<const MergeInput> inputs, const MergeOptions& options);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_DATASET_MERGE_H_
