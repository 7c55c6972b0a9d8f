// Whole-file and streamed reads and atomic writes, shared by model files, datasets, checkpoints,
// NGSIM and SUMO input.
#ifndef TRAJPRED_UTIL_FILE_IO_H_
#define TRAJPRED_UTIL_FILE_IO_H_

#include <cstdint>
#include <functional>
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

// The file's bytes in order, in pieces of at most `chunk_bytes`, to `consume`, for input too large
// to hold whole (SUMO FCD files run to gigabytes). Opening fails as ReadFileBytes does; a read
// error is DataLoss naming the path; the first non-OK status `consume` returns ends the read and
// is the result.
absl::Status ReadFileInChunks(const std::string& path, size_t chunk_bytes,
                              const std::function<absl::Status(absl::string_view)>& consume);

// Writes through a temporary file in the same directory and a rename, so that a reader (or a
// server watching the path) sees either the old file or the whole new one.
absl::Status WriteFileAtomically(const std::string& path, absl::string_view bytes);

}  // namespace trajpred

#endif  // TRAJPRED_UTIL_FILE_IO_H_
