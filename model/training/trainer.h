// Training of one neural architecture on a dataset's training pieces, as the paper does it:
// PyTorch-default initialisation from the seed, the paper's loss, Adam, mini-batches of the
// shuffled training pieces (a new permutation per epoch, from the seed and the epoch number;
// the last batch may be short). Single-threaded and deterministic: the same dataset, options
// and seed give the same weights bit for bit, whether or not the run was interrupted and
// resumed from its checkpoint.
//
// Beyond the paper, each off by default: whole vehicles of the training pieces held out as a
// validation set (model/training/vehicle_folds.h, seeded by the seed) and evaluated after every
// epoch; early stopping on it, which returns the weights of the epoch with the lowest
// validation RMSE averaged over the five horizons; AdamW's decoupled weight decay; and two
// augmentations drawn per piece and epoch from the seed (model/training/augmentation.h).
//
// For fine-tuning: starting weights in place of the initialisation (a pre-trained model of the
// same architecture; Adam's moments and step count still start at zero), per-layer-group
// learning-rate factors that can freeze a group (model/training/layer_groups.h), and mixed
// training, where each epoch draws its pieces from several inputs in proportion to weights.
#ifndef TRAJPRED_MODEL_TRAINING_TRAINER_H_
#define TRAJPRED_MODEL_TRAINING_TRAINER_H_

#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/types/span.h"
#include "model/core/architecture.h"
#include "model/core/model_params.h"
#include "model/core/trained_range.h"
#include "model/dataset/dataset.h"
#include "model/training/checkpoint.h"

namespace trajpred {

struct TrainOptions {
  std::string recipe = "paper";  // the name of the preset these options came from (a record)
  Architecture arch = Architecture::kCnnLstm;
  int epochs = 20;  // 0 only with `init`: its weights are returned as they are
  int batch = 8;
  double lr = 1e-3;
  uint64_t seed = 1;
  // Written after every epoch; when the file exists at the start, training resumes from it
  // (after checking that it belongs to this run).
  std::string checkpoint_path;
  bool validate = false;  // evaluate on the test pieces after every epoch (monitoring only)
  double validation_fraction = 0;  // of the training pieces, whole vehicles; 0: none
  // Stop after this many epochs without a lower validation RMSE and return the best epoch's
  // weights; 0: run every epoch and return the last. Needs a validation set.
  int early_stopping = 0;
  double weight_decay = 0;        // AdamW; 0 is the paper's Adam
  bool mirror = false;            // each piece mirrored (MirrorPiece) with probability 1/2
  double neighbour_noise_ft = 0;  // sigma of AddNeighbourNoise, feet; 0: none
  // The weights training starts from instead of InitParams(arch, seed); their architecture must
  // be `arch`. init_sha256 names them in the checkpoint's run (the weights file's SHA-256).
  std::optional<ModelParams<float>> init;
  // What the network's outputs are relative to (model_params.h): with kConstantVelocity the
  // targets are the futures minus the ego's constant-velocity extrapolation (after augmentation)
  // and the returned parameters carry the base, so their predictor adds it back. An init must
  // have the same base.
  OutputBase output_base = OutputBase::kOrigin;
  std::string init_sha256;
  // Learning-rate factor per layer group (layer_groups.h); 0 freezes the group: its tensors
  // stay bit for bit those it started with. A group not listed trains at lr.
  std::map<std::string, double> lr_scale;
  // Mixed training: mix_input[i] is the input (0 … mix_weights.size() − 1) that piece i of the
  // dataset came from, and each epoch draws its pieces from the inputs' training pieces in
  // proportion to mix_weights (MixedEpochOrder). Both empty: each training piece once per epoch.
  std::vector<double> mix_weights;
  std::vector<uint32_t> mix_input;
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
  ModelParams<float> params;  // the last epoch's, or with early stopping the best epoch's
  std::vector<EpochRecord> history;
  int resumed_epochs = 0;                 // epochs taken from the checkpoint
  int best_epoch = 0;                     // the epoch `params` are from
  std::vector<size_t> fit_pieces;         // the training pieces the weights were fitted on
  std::vector<size_t> validation_pieces;  // the training pieces held out to validate
  // Some fitted piece had an empty slot: the weights' metadata should say so
  // (kEmptySlotsKey, model/weights/model_file.h).
  bool trained_with_empty_slots = false;
  // The ego motion of the fitted pieces (model/core/trained_range.h): the weights' metadata
  // should record it (kTrainedRangeKey, TrainedRangeJson).
  std::optional<TrainedRange> trained_range;
};

// The mean over the five horizons of an epoch's validation RMSE, the score early stopping
// minimises.
double ValidationScore(const std::array<double, kHorizons>& rmse);

// Trains on `data` with the slot masks of its pieces: `masks` is empty (every slot of every
// piece present) or holds one mask per piece (scene_layout.h), which go with their pieces
// through batching, mirroring and evaluation. InvalidArgument when its size is neither or a
// mask fails CheckSlotMasks. Masks with empty slots are part of the run a checkpoint belongs to.
absl::StatusOr<TrainResult> Train(const Dataset& data, absl::Span<const SlotMask> masks,
                                  const TrainOptions& options,
                                  const TrainCallbacks& callbacks = {});
// Every slot of every piece present.
absl::StatusOr<TrainResult> Train(const Dataset& data, const TrainOptions& options,
                                  const TrainCallbacks& callbacks = {});

// SHA-256 (hex) of the pieces' scenes, futures and split flags: what the model was trained and
// tested on, independent of how the file that held them was written.
std::string DatasetChecksum(const Dataset& data);

// The permutation of `count` indices used for `epoch` (1-based) under `seed`.
std::vector<size_t> EpochOrder(size_t count, uint64_t seed, int epoch);

// The order of one epoch of mixed training over pieces whose inputs are `input_of` (one per
// piece, each < weights.size()): as many positions as pieces, indices into `input_of`. Input k
// gets the share weights[k] / Σ weights of them (largest remainder, so the shares sum to the
// count), drawn from its own pieces as successive seeded permutations (each piece once before
// any twice); the whole is then shuffled. An input of weight 0 gets none. The weights must be
// ≥ 0 with a positive sum, and an input of positive weight must have a piece.
std::vector<size_t> MixedEpochOrder(const std::vector<uint32_t>& input_of,
                                    const std::vector<double>& weights, uint64_t seed, int epoch);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_TRAINING_TRAINER_H_
