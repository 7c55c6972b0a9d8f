#include "client/replay_input.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <utility>

#include "absl/strings/str_cat.h"

namespace trajpred::client {

absl::Status ReplayInput::Validate() const {
  if (ngsim.empty() == sumo_fcd.empty()) {
    return absl::InvalidArgumentError(ngsim.empty() ? "--ngsim FILE or --sumo_fcd FILE is required"
                                                    : "--ngsim and --sumo_fcd exclude each other");
  }
  if (!(sumo_lane_width >= 1 && sumo_lane_width <= 10)) {
    return absl::InvalidArgumentError(
        absl::StrCat("--sumo_lane_width must be between 1 and 10 m, got ", sumo_lane_width));
  }
  if (!std::isfinite(sumo_median_y)) {
    return absl::InvalidArgumentError("--sumo_median_y must be finite");
  }
  if (period < 0) {
    return absl::InvalidArgumentError(absl::StrCat("--period must be >= 0, got ", period));
  }
  return absl::OkStatus();
}

TrackInput ReplayInput::track_input() const {
  if (ngsim.empty()) return TrackInput{sumo_fcd, TrackFormat::kSumoFcd};
  return TrackInput{ngsim, TrackFormat::kNgsim};
}

absl::StatusOr<TrackFile> ReadReplayInput(const ReplayInput& input) {
  const TrackInput file_input = input.track_input();
  TrackReadOptions read_options;
  read_options.ngsim.location = input.location;
  read_options.sumo.median_y_m = input.sumo_median_y;
  read_options.sumo.lane_width_m = input.sumo_lane_width;
  absl::StatusOr<TrackFile> track_file = ReadTrackFile(file_input, read_options);
  if (!track_file.ok()) {
    const absl::Status& s = track_file.status();
    if (absl::IsInvalidArgument(s) || absl::IsResourceExhausted(s)) return s;
    const char* flag = file_input.format == TrackFormat::kNgsim ? "--ngsim" : "--sumo_fcd";
    return absl::NotFoundError(absl::StrCat(flag, ": ", s.message()));
  }
  TrackFile& file = *track_file;
  if (file.recordings.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(file_input.path, ": no track was accepted"));
  }
  if (input.period >= static_cast<int64_t>(file.recordings.size())) {
    return absl::InvalidArgumentError(absl::StrCat("--period ", input.period, ": the file holds ",
                                                   file.recordings.size(), " recording period(s)"));
  }
  if (file.recordings[input.period].tracks.empty()) {
    return absl::InvalidArgumentError("the recording period holds no tracks");
  }
  return std::move(file);
}

absl::StatusOr<FrameRange> ReplayedFrames(const Recording& recording,
                                          const std::optional<FrameRange>& selected) {
  FrameRange frames{INT32_MAX, INT32_MIN};
  for (const Track& t : recording.tracks) {
    frames.first = std::min(frames.first, t.first_frame);
    frames.last = std::max(frames.last, t.last_frame());
  }
  if (!selected) return frames;
  if (selected->first > frames.last || selected->last < frames.first) {
    return absl::InvalidArgumentError(absl::StrCat(
        "--frames ", selected->first, "-", selected->last,
        " selects no frame of the recording (frames ", frames.first, "-", frames.last, ")"));
  }
  return FrameRange{std::max(frames.first, selected->first), std::min(frames.last, selected->last)};
}

}  // namespace trajpred::client
