#include "model/ngsim/track_file.h"

#include "model/weights/sha256.h"
#include "util/file_io.h"

namespace trajpred {

absl::StatusOr<TrackFile> ReadTrackFile(const TrackInput& input, const TrackReadOptions& options) {
  TrackFile out;
  if (input.format == TrackFormat::kSumoFcd) {
    absl::StatusOr<SumoFcdFile> fcd = ReadSumoFcd(input.path, options.sumo);
    if (!fcd.ok()) return fcd.status();
    out.file = std::move(fcd->file);
    out.sha256 = std::move(fcd->sha256);
    return out;
  }
  absl::StatusOr<std::string> bytes = ReadFileBytes(input.path);
  if (!bytes.ok()) return bytes.status();
  out.sha256 = Sha256Hex(*bytes);
  absl::StatusOr<NgsimFile> file = ParseNgsim(input.path, *bytes, options.ngsim);
  if (!file.ok()) return file.status();
  out.file = std::move(*file);
  return out;
}

}  // namespace trajpred
