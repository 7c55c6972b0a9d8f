// The vehicles present at each frame of a recording, as the neighbour search takes them
// (model/scene/neighbours.h): what a traffic centre would see frame by frame.
#ifndef TRAJPRED_MODEL_TRACKS_FRAME_INDEX_H_
#define TRAJPRED_MODEL_TRACKS_FRAME_INDEX_H_

#include <cstdint>
#include <vector>

#include "absl/types/span.h"
#include "model/scene/neighbours.h"
#include "model/tracks/track.h"

namespace trajpred {

// Vehicles sorted by id within a frame; `recording` must outlive the index.
class FrameIndex {
 public:
  explicit FrameIndex(const Recording& recording);
  // Empty outside the recording.
  absl::Span<const VehicleState> at(int32_t frame) const;
  // The track of at(frame)[i].
  const Track& track(int32_t frame, int i) const;
  // The index of `vehicle_id` in at(frame), or -1.
  int Find(int32_t frame, int32_t vehicle_id) const;

 private:
  size_t Offset(int32_t frame) const { return offsets_[frame - first_frame_]; }
  const Recording* recording_;
  int32_t first_frame_ = 0;
  std::vector<size_t> offsets_;  // frames + 1 entries
  std::vector<VehicleState> states_;
  std::vector<uint32_t> track_of_;  // parallel to states_
};

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_TRACKS_FRAME_INDEX_H_
