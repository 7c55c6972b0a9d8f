// One trajectory file of either kind the pipeline reads — NGSIM (any of its shapes) or SUMO FCD —
// as recording periods of tracks, with the SHA-256 of its bytes for provenance.
#ifndef TRAJPRED_MODEL_NGSIM_TRACK_FILE_H_
#define TRAJPRED_MODEL_NGSIM_TRACK_FILE_H_

#include <string>

#include "absl/status/statusor.h"
#include "model/ngsim/ngsim_reader.h"
#include "model/ngsim/sumo_fcd_reader.h"

namespace trajpred {

enum class TrackFormat { kNgsim, kSumoFcd };

struct TrackInput {
  std::string path;
  TrackFormat format = TrackFormat::kNgsim;
};

struct TrackReadOptions {
  NgsimReadOptions ngsim;
  SumoFcdOptions sumo;
};

struct TrackFile {
  NgsimFile file;
  std::string sha256;
};

absl::StatusOr<TrackFile> ReadTrackFile(const TrackInput& input, const TrackReadOptions& options);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_NGSIM_TRACK_FILE_H_
