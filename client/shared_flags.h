// The trajpred-client flags that more than one of its commands takes, besides the connection's
// (client/connection.h): --model (predict, batch, info, replay), --ngsim and --period (predict,
// replay). Only trajpred-client links them; trajpred-load has flags of the same names of its own.
#ifndef TRAJPRED_CLIENT_SHARED_FLAGS_H_
#define TRAJPRED_CLIENT_SHARED_FLAGS_H_

#include <cstdint>
#include <optional>
#include <string>

#include "absl/flags/declare.h"

ABSL_DECLARE_FLAG(std::string, model);
ABSL_DECLARE_FLAG(std::string, ngsim);
ABSL_DECLARE_FLAG(std::optional<int32_t>, period);

#endif  // TRAJPRED_CLIENT_SHARED_FLAGS_H_
