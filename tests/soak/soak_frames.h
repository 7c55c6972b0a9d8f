// The road traffic the soak's streams replay: frames of the shared NGSIM chunk as a traffic
// centre would send them, or, when the chunk is absent, a synthetic five-lane road.
#ifndef TRAJPRED_TESTS_SOAK_SOAK_FRAMES_H_
#define TRAJPRED_TESTS_SOAK_SOAK_FRAMES_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "trajpred/v1/stream.pb.h"

namespace trajpred::soak {

struct ReplayFrames {
  std::vector<trajpred::v1::SceneFrame> frames;  // time_us strictly increasing
  std::string source;                            // for the report: the file, or "synthetic"
};

// Frames first..last of the first recording of the NGSIM file at `path`. NotFound when the file
// does not exist (the caller may fall back to SyntheticFrames); any other error names the file.
absl::StatusOr<ReplayFrames> NgsimFrames(const std::string& path, int32_t first, int32_t last);

// `count` frames at 10 Hz of 40 vehicles in five lanes at 20–30 m/s, every vehicle present in
// every frame, so every neighbourhood is complete once the histories are long enough.
ReplayFrames SyntheticFrames(int count);

}  // namespace trajpred::soak

#endif  // TRAJPRED_TESTS_SOAK_SOAK_FRAMES_H_
