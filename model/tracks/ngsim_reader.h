// Reading NGSIM trajectory files (docs/MODEL.md) into recording periods of gap-free vehicle tracks.
//
// The three shapes users have are told apart by content, not by file name: the original
// header-less whitespace `.txt` (18 columns), per-period CSVs with a header (old or new column
// spellings), and the combined 25-column CSV with `Location` (rows of other locations are
// skipped; the rest is split into recording periods by Global_Time − 100 ms × Frame_ID, which is
// constant within one period). Gzip input (any of the shapes) is inflated first (util/gzip.h).
//
// The problems (problem_log.h, "FILE:LINE: what"): a line with the wrong number of fields, a
// field the pipeline uses that is not a number or out of range, a repeated (Vehicle_ID,
// Frame_ID), a gap inside a track, a Global_Time step that is not 100 ms between consecutive
// frames. In strict mode the first problem found is the error. Otherwise the vehicle's track is
// dropped (all its rows in this file, since a broken row may not say which period it belongs
// to), the problem is counted, and reading goes on.
#ifndef TRAJPRED_MODEL_TRACKS_NGSIM_READER_H_
#define TRAJPRED_MODEL_TRACKS_NGSIM_READER_H_

#include <cstdint>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "model/tracks/track.h"

namespace trajpred {

struct NgsimReadOptions {
  bool strict = false;
  std::string location = "us-101";  // for combined CSVs; compared case-insensitively
  // Gzip input inflating to more than this is refused (a decompression bomb would otherwise
  // take all memory); above the size of any one NGSIM file.
  int64_t max_inflated_bytes = int64_t{2} << 30;
};

// `bytes` is the file's content (gzip or plain); `name` prefixes every message.
absl::StatusOr<TrackFile> ParseNgsim(absl::string_view name, absl::string_view bytes,
                                     const NgsimReadOptions& options);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_TRACKS_NGSIM_READER_H_
