// One trajectory file of either kind the pipeline reads — NGSIM (any of its shapes) or SUMO FCD —
// as recording periods of tracks, with the SHA-256 of its bytes for provenance.
#ifndef TRAJPRED_MODEL_TRACKS_TRACK_FILE_H_
#define TRAJPRED_MODEL_TRACKS_TRACK_FILE_H_

#include <string>

#include "absl/status/statusor.h"
#include "model/tracks/ngsim_reader.h"
#include "model/tracks/sumo_fcd_reader.h"
#include "model/tracks/track.h"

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

// Sets TrackFile::sha256 for either format.
absl::StatusOr<TrackFile> ReadTrackFile(const TrackInput& input, const TrackReadOptions& options);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_TRACKS_TRACK_FILE_H_
