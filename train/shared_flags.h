// The flags several `trajpred` commands take, defined once in shared_flags.cc; each command
// lists the ones it uses.
#ifndef TRAJPRED_TRAIN_SHARED_FLAGS_H_
#define TRAJPRED_TRAIN_SHARED_FLAGS_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/flags/declare.h"

ABSL_DECLARE_FLAG(std::string, dataset);               // train, evaluate, plot
ABSL_DECLARE_FLAG(std::vector<std::string>, weights);  // predict (one), evaluate, plot
ABSL_DECLARE_FLAG(std::string, out);                   // dataset, train
ABSL_DECLARE_FLAG(uint64_t, seed);                     // dataset, train

#endif  // TRAJPRED_TRAIN_SHARED_FLAGS_H_
