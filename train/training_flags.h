// The flags that say how a model is trained, shared by `trajpred train` and `trajpred crossval`
// so that a cross-validated recipe is exactly the one `train` runs. A recipe is a named set of
// their values; a flag given on the command line overrides its recipe's value.
//   paper:    the paper's protocol — 20 epochs of Adam, no validation set, no regularisation
//             or augmentation (the default, so the paper's experiment stays reproducible);
//   improved: for small data — 30 epochs at most with early stopping (patience 4) on 20 % of
//             the training vehicles, AdamW weight decay 0.01, lateral mirror, 1 ft neighbour
//             noise.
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

// The names of those flags, for a command's flag list.
std::vector<std::string> TrainingFlagNames();

// What a weights file's metadata records of the options: recipe and every value it set.
std::map<std::string, std::string> RecipeMetadata(const TrainOptions& options);

}  // namespace trajpred

#endif  // TRAJPRED_TRAIN_TRAINING_FLAGS_H_
