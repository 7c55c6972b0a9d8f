// A training checkpoint: everything a rerun needs to continue exactly where a run stopped (the
// parameters, Adam's state, the epochs done and their records), and what it must match to be
// resumed (architecture, seed, batch size, learning rate, dataset checksum, and the options of
// validation, regularisation and augmentation that are not off). Stored as safetensors (1-D F32
// tensors "param/…", "adam_m/…", "adam_v/…", with early stopping "best/…", in the layers' layouts),
// written atomically, so a crash mid-write leaves the previous checkpoint intact.
#ifndef TRAJPRED_MODEL_TRAINING_CHECKPOINT_H_
#define TRAJPRED_MODEL_TRAINING_CHECKPOINT_H_

#include <array>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "model/core/model_params.h"
#include "model/training/evaluation.h"

namespace trajpred {

struct EpochRecord {
  int epoch = 0;          // 1-based
  double train_loss = 0;  // mean paper loss over the epoch's batches (feet², weighted)
  double seconds = 0;     // wall time of the epoch's training steps
  std::optional<std::array<double, kHorizons>> test_rmse;  // metres, when monitoring was asked
  // Metres on the validation vehicles held out of the training pieces, when there are any.
  std::optional<std::array<double, kHorizons>> validation_rmse;
};

struct Checkpoint {
  ModelParams<float> params;
  ModelParams<float> adam_m;
  ModelParams<float> adam_v;
  int64_t adam_steps = 0;
  std::vector<EpochRecord> history;        // one per epoch done
  std::optional<ModelParams<float>> best;  // early stopping: the best validation epoch's weights
  std::map<std::string, std::string> run;  // what a resume must match
};

absl::Status SaveCheckpoint(const std::string& path, const Checkpoint& checkpoint);

// Reads a checkpoint for parameters shaped like `like`. InvalidArgument (naming the path and
// the problem) when the file is not a checkpoint of that architecture.
absl::StatusOr<Checkpoint> LoadCheckpoint(const std::string& path, const ModelParams<float>& like);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_TRAINING_CHECKPOINT_H_
