#include "client/shared_flags.h"

#include "absl/flags/flag.h"

ABSL_FLAG(std::string, model, "", "model name on the server (default: the server's default)");
ABSL_FLAG(std::string, ngsim, "", "NGSIM trajectory file (any of its three shapes, gzip or not)");
ABSL_FLAG(std::optional<int32_t>, period, std::nullopt,
          "recording period of the NGSIM file, 0-based by start time (default: the first; "
          "predict: the first holding --vehicle)");
