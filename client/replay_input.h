// The recorded traffic `trajpred-client replay` streams and `score` compares against: an NGSIM or
// a SUMO FCD file, one of its recording periods, and the frames of it that are replayed. Fields
// are named after the flags that set them, and errors name those flags.
#ifndef TRAJPRED_CLIENT_REPLAY_INPUT_H_
#define TRAJPRED_CLIENT_REPLAY_INPUT_H_

#include <cstdint>
#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "model/tracks/ngsim_reader.h"
#include "model/tracks/track_file.h"

namespace trajpred::client {

// Frames first … last of a recording, inclusive.
struct FrameRange {
  int32_t first = 0;
  int32_t last = 0;
  int64_t size() const { return int64_t{last} - first + 1; }
};

struct ReplayInput {
  // Exactly one of the two: an NGSIM file (any of its shapes, gzip or not) or a SUMO FCD file of
  // a straight corridor along +x.
  std::string ngsim;
  std::string sumo_fcd;
  // SUMO FCD only: the y (m) of the median-side lane border, finite, and the lane width lanes are
  // numbered by, 1–10 m.
  double sumo_median_y = 0;
  double sumo_lane_width = 3.2;
  // Combined NGSIM CSVs only: the location read.
  std::string location = "us-101";
  // The recording period, 0-based by start time; ≥ 0.
  int32_t period = 0;

  // InvalidArgument naming the first flag out of range.
  absl::Status Validate() const;
  // The file named, and its format.
  TrackInput track_input() const;
};

// Reads the file `input` names (which must be valid). Errors: NotFound naming the flag when the
// file cannot be read; InvalidArgument (a malformed file, no track accepted, no period
// `input.period`, an empty period) and ResourceExhausted (gzip inflating beyond the limit) as
// the reader reports them.
absl::StatusOr<TrackFile> ReadReplayInput(const ReplayInput& input);

// The frames of `recording` (which holds a track) from its first vehicle's first frame to its
// last vehicle's last, cut to `selected` (--frames; nullopt: all of them). InvalidArgument when
// `selected` holds no frame of the recording.
absl::StatusOr<FrameRange> ReplayedFrames(const Recording& recording,
                                          const std::optional<FrameRange>& selected);

}  // namespace trajpred::client

#endif  // TRAJPRED_CLIENT_REPLAY_INPUT_H_
