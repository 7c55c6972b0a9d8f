// The flags that say how a model is trained, shared by `trajpred train` and `trajpred crossval`
// so that a cross-validated recipe is exactly the one `train` runs. A recipe is a named set of
// their values; a flag given on the command line overrides its recipe's value.
//   paper:    the paper's protocol — 20 epochs of Adam, no validation set, no regularisation
//             or augmentation (the default, so the paper's experiment stays reproducible);
//   improved: for small data — 30 epochs at most with early stopping (patience 4) on 20 % of
//             the training vehicles, AdamW weight decay 0.01, lateral mirror, 1 ft neighbour
//             noise.
// Beside the recipe, for fine-tuning: --init (the weights to start from), --freeze and --lr_scale
// (per layer group, model/training/layer_groups.h).
#ifndef TRAJPRED_TRAIN_TRAINING_FLAGS_H_
#define TRAJPRED_TRAIN_TRAINING_FLAGS_H_

#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "model/training/trainer.h"

namespace trajpred {

// The options of the flags (architecture and checkpoint left as they are in TrainOptions).
// InvalidArgument naming the flag when a value is out of range.
absl::StatusOr<TrainOptions> TrainOptionsFromFlags();

// With --init, reads that weights file into options->init and init_sha256 (InvalidArgument naming
// both architectures when its is not options->arch) and returns what the new weights' metadata
// records of it: "init" (JSON: its path and SHA-256, and its own record of architecture, dataset,
// recipe and init), "init_sha256", and that the optimizer state started fresh. Without, nothing.
absl::StatusOr<std::map<std::string, std::string>> LoadInitFromFlags(TrainOptions* options);

// The names of those flags, for a command's flag list.
std::vector<std::string> TrainingFlagNames();

// What a weights file's metadata records of the options: recipe and every value it set, and
// the frozen and scaled layer groups when there are any ("frozen", "lr_scale").
std::map<std::string, std::string> RecipeMetadata(const TrainOptions& options);

}  // namespace trajpred

#endif  // TRAJPRED_TRAIN_TRAINING_FLAGS_H_
