// Reading SUMO floating-car data (`sumo --fcd-output`, XML, plain or gzip) into the track form the
// NGSIM reader produces, so that datasets, replays and scores treat simulated corridors exactly
// as recorded ones (docs/DATASET.md, "SUMO FCD").
//
// The file is parsed as it is read (expat, util/gzip.h), never held whole: FCD of a long corridor
// runs to gigabytes. The corridor must be straight along SUMO's +x axis, its median-side border at
// y = median_y_m, lanes of lane_width_m to its right (what scripts/sumo/make_scenario.py builds):
//   lateral (NGSIM Local_X) = median_y_m − y, longitudinal (Local_Y) = x, both in feet;
//   lane = 1 + floor(lateral / lane_width_m), so lane 1 is next to the median as in NGSIM;
//   frame = time / 100 ms, Global_Time = time in ms; vehicle ids are numbered 1, 2, … in the
//   order the vehicles first appear. NGSIM's Preceding/Following columns are 0 (unknown).
// Every <timestep> must follow the previous one by exactly 0.1 s (SUMO --step-length 0.1, no
// --fcd-output.period): anything else is an error naming the line. A vehicle's problems (a
// missing or non-numeric x/y, a position beside the median, two rows in one step, a gap in its
// track, e.g. a teleport) drop its track and are reported as the NGSIM reader's are
// (problem_log.h); in strict mode the first is the error.
#ifndef TRAJPRED_MODEL_TRACKS_SUMO_FCD_READER_H_
#define TRAJPRED_MODEL_TRACKS_SUMO_FCD_READER_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "model/tracks/track.h"

namespace trajpred {

struct SumoFcdOptions {
  bool strict = false;
  double median_y_m = 0;
  double lane_width_m = 3.2;  // SUMO's default lane width
  // More vehicle rows than this is ResourceExhausted (a row takes ~48 bytes once read, so the
  // default bounds the tracks at ~10 GB; a gzip bomb of rows would otherwise take all memory).
  int64_t max_rows = 200'000'000;
};

struct SumoFcdFile {
  TrackFile file;  // one recording, or none when no vehicle was accepted; sha256 set
  int64_t timesteps = 0;
  // The SUMO id of each numbered vehicle: sumo_ids[id − 1].
  std::vector<std::string> sumo_ids;
};

// NotFound/PermissionDenied/DataLoss for the file itself; InvalidArgument naming FILE:LINE for
// XML that is not well-formed, a root element other than <fcd-export>, a bad time step, or what
// no FCD file has and would cost more than its size to parse: elements nested more than 8 deep,
// an XML token (tag, comment, declaration) still unfinished after 1 MiB, an entity declaration.
absl::StatusOr<SumoFcdFile> ReadSumoFcd(const std::string& path, const SumoFcdOptions& options);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_TRACKS_SUMO_FCD_READER_H_
