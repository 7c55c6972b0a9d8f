#include "tests/soak/soak_frames.h"

#include <filesystem>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "client/replay_frames.h"
#include "model/tracks/frame_index.h"
#include "model/tracks/ngsim_reader.h"
#include "util/file_io.h"

namespace trajpred::soak {

absl::StatusOr<ReplayFrames> NgsimFrames(const std::string& path, int32_t first, int32_t last) {
  if (!std::filesystem::exists(path)) {
    return absl::NotFoundError(absl::StrCat("no NGSIM file at ", path));
  }
  absl::StatusOr<std::string> bytes = ReadFileBytes(path);
  if (!bytes.ok()) return bytes.status();
  absl::StatusOr<TrackFile> file = ParseNgsim(path, *bytes, {});
  if (!file.ok()) return file.status();
  if (file->recordings.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(path, " holds no recording"));
  }
  const FrameIndex index(file->recordings.front());
  ReplayFrames out;
  out.source = path;
  for (int32_t f = first; f <= last; ++f) {
    trajpred::v1::SceneFrame frame = client::NgsimSceneFrame(index, f);
    if (frame.vehicles_size() > 0) out.frames.push_back(std::move(frame));
  }
  if (out.frames.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, " has no vehicle in frames ", first, "-", last));
  }
  return out;
}

ReplayFrames SyntheticFrames(int count) {
  constexpr int kLanes = 5;
  constexpr int kPerLane = 8;
  constexpr double kLaneWidthM = 3.7;
  constexpr double kGapM = 30;
  ReplayFrames out;
  out.source = "synthetic";
  for (int f = 0; f < count; ++f) {
    trajpred::v1::SceneFrame frame;
    frame.set_frame_id(f);
    frame.set_time_us(static_cast<int64_t>(f) * client::kNgsimFrameUs);
    const double t = f * 0.1;
    for (int lane = 1; lane <= kLanes; ++lane) {
      // Each lane at its own speed, so the vehicles of adjacent lanes pass one another.
      const double speed = 20.0 + 2.5 * (lane - 1);
      for (int k = 0; k < kPerLane; ++k) {
        trajpred::v1::VehicleObservation* v = frame.add_vehicles();
        v->set_id(lane * 100 + k + 1);
        v->set_lane(lane);
        v->set_x((lane - 0.5) * kLaneWidthM);
        v->set_y(k * kGapM + speed * t);
      }
    }
    out.frames.push_back(std::move(frame));
  }
  return out;
}

}  // namespace trajpred::soak
