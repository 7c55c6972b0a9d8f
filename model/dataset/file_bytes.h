// Reading a whole file in one piece, at the speed of the page cache: the NGSIM reader and the
// dataset loader read files of hundreds of megabytes.
#ifndef TRAJPRED_MODEL_DATASET_FILE_BYTES_H_
#define TRAJPRED_MODEL_DATASET_FILE_BYTES_H_

#include <string>

#include "absl/status/statusor.h"

namespace trajpred {

// NotFound, PermissionDenied or DataLoss (a read error, a file that is a directory) naming
// the path.
absl::StatusOr<std::string> ReadWholeFile(const std::string& path);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_DATASET_FILE_BYTES_H_
