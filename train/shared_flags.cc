#include "train/shared_flags.h"

#include "absl/flags/flag.h"

ABSL_FLAG(std::string, dataset, "",
          "dataset file written by `trajpred dataset` (train: its training pieces; evaluate and "
          "plot: its test pieces)");
ABSL_FLAG(std::vector<std::string>, weights, {},
          "weights files (safetensors) written by `trajpred train`, as a comma list "
          "(a.safetensors,b.safetensors); predict takes one and, without it, uses the "
          "constant-velocity baseline");
ABSL_FLAG(std::string, out, "", "file to write: the dataset file (dataset), the weights (train)");
ABSL_FLAG(uint64_t, seed, 1,
          "seed of the random choices: the split (dataset), the initialisation and shuffling "
          "(train)");
