#include "model/tracks/track_file.h"

#include "model/weights/sha256.h"
#include "util/file_io.h"

namespace trajpred {

absl::StatusOr<TrackFile> ReadTrackFile(const TrackInput& input, const TrackReadOptions& options) {
  if (input.format == TrackFormat::kSumoFcd) {
    absl::StatusOr<SumoFcdFile> fcd = ReadSumoFcd(input.path, options.sumo);
    if (!fcd.ok()) return fcd.status();
    return std::move(fcd->file);
  }
  absl::StatusOr<std::string> bytes = ReadFileBytes(input.path);
  if (!bytes.ok()) return bytes.status();
  absl::StatusOr<TrackFile> file = ParseNgsim(input.path, *bytes, options.ngsim);
  if (!file.ok()) return file.status();
  file->sha256 = Sha256Hex(*bytes);
  return file;
}

}  // namespace trajpred
