// Whole-file reads and atomic writes, shared by model files, datasets, checkpoints and NGSIM input.
#ifndef TRAJPRED_UTIL_FILE_IO_H_
#define TRAJPRED_UTIL_FILE_IO_H_

#include <cstdint>
#include <limits>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace trajpred {

// The whole file in one read at the speed of the page cache (NGSIM files and datasets are
// hundreds of megabytes). NotFound, PermissionDenied or DataLoss (a read error, a path that is
// not a regular file), naming the path. A FIFO, device or socket is refused without blocking.
// A file larger than `max_bytes` (also one that grows past it while being read) is
// ResourceExhausted naming both sizes, and no more than max_bytes + 1 bytes are ever held.
absl::StatusOr<std::string> ReadFileBytes(const std::string& path,
                                          int64_t max_bytes = std::numeric_limits<int64_t>::max());

// Writes through a temporary file in the same directory and a rename, so that a reader (or a
// server watching the path) sees either the old file or the whole new one.
absl::Status WriteFileAtomically(const std::string& path, absl::string_view bytes);

}  // namespace trajpred

#endif  // TRAJPRED_UTIL_FILE_IO_H_
