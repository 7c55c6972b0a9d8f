// Training of one neural architecture on a dataset's training pieces, as the paper does it:
// PyTorch-default initialisation from the seed, the paper's loss, Adam, mini-batches of the
// shuffled training pieces (a new permutation per epoch, from the seed and the epoch number;
// the last batch may be short). Single-threaded and deterministic: the same dataset, options
// and seed give the same weights bit for bit, whether or not the run was interrupted and
// resumed from its checkpoint.
#ifndef TRAJPRED_MODEL_TRAINING_TRAINER_H_
#define TRAJPRED_MODEL_TRAINING_TRAINER_H_

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "model/core/architecture.h"
#include "model/core/model_params.h"
#include "model/dataset/dataset.h"
#include "model/training/checkpoint.h"

namespace trajpred {

struct TrainOptions {
  Architecture arch = Architecture::kCnnLstm;
  int epochs = 20;
  int batch = 8;
  double lr = 1e-3;
  uint64_t seed = 1;
  // Written after every epoch; when the file exists at the start, training resumes from it
  // (after checking that it belongs to this run).
  std::string checkpoint_path;
  bool validate = false;  // evaluate on the test pieces after every epoch (monitoring only)
};

struct TrainProgress {
  int epoch;  // 1-based
  int epochs;
  int64_t batch;           // batches done in this epoch
  int64_t batches;         // per epoch
  double epoch_loss;       // running mean of this epoch's batch losses
  double elapsed_seconds;  // since this run (not the resumed one) started training
  double eta_seconds;      // for the remaining epochs of this run, from the pace so far
};

struct TrainCallbacks {
  std::function<void(const TrainProgress&)> on_batch;  // after every batch; may be empty
  std::function<void(const EpochRecord&)> on_epoch;    // after every epoch (also resumed ones)
};

struct TrainResult {
  ModelParams<float> params;
  std::vector<EpochRecord> history;
  int resumed_epochs = 0;  // epochs taken from the checkpoint
};

absl::StatusOr<TrainResult> Train(const Dataset& data, const TrainOptions& options,
                                  const TrainCallbacks& callbacks = {});

// SHA-256 (hex) of the pieces' scenes, futures and split flags: what the model was trained and
// tested on, independent of how the file that held them was written.
std::string DatasetChecksum(const Dataset& data);

// The permutation of `count` indices used for `epoch` (1-based) under `seed`.
std::vector<size_t> EpochOrder(size_t count, uint64_t seed, int epoch);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_TRAINING_TRAINER_H_
