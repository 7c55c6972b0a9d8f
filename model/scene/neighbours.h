// The eight neighbours of docs/MODEL.md for one ego in one frame of traffic.
//
// Takes plain per-frame data (id, lane, x, y), so that the offline dataset builder and a server
// receiving live frames share it. Lanes are numbered as in NGSIM: "left" is lane − 1.
//   geometric: own-lane preceding/following are the nearest vehicles ahead of/behind the ego by y
//     within its lane; "nearest" in a side lane is the smallest |Δy|, and slots 1/3 and 7/9 are
//     that vehicle's own following/preceding by y within its lane.
//   columns: as the NGSIM authors did, every preceding/following (slots 1, 3, 4, 6, 7, 9) is taken
//     from the vehicle's Preceding/Following fields instead, and kept only when that vehicle is in
//     the frame; the side-lane nearest (slots 2, 8) is geometric, as NGSIM has no column for it.
// Ties in y or |Δy| are broken by the smaller id, so the result never depends on input order.
// Ids must be unique within a frame (and positive when the columns mode is used: 0 means none),
// and y finite; otherwise the slots are unspecified, but every call still returns.
#ifndef TRAJPRED_MODEL_SCENE_NEIGHBOURS_H_
#define TRAJPRED_MODEL_SCENE_NEIGHBOURS_H_

#include <array>
#include <cstdint>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/types/span.h"
#include "model/core/scene_layout.h"

namespace trajpred {

struct VehicleState {
  int32_t id = 0;
  int32_t lane = 0;
  double x = 0;           // lateral
  double y = 0;           // longitudinal, direction of travel
  int32_t preceding = 0;  // only read in the columns mode; 0 when none
  int32_t following = 0;
};

enum class NeighbourMode { kGeometric, kColumns };

inline constexpr int kNoVehicle = -1;

struct Neighbours {
  // Slot order of docs/MODEL.md, the ego at kEgoSlot; kNoVehicle where the slot is empty.
  std::array<int32_t, kSlots> ids;
  std::array<int, kSlots> index;  // into the frame; kNoVehicle where empty
  int missing() const;
  bool complete() const { return missing() == 0; }
};

// The search over one frame, for every ego of it: building it sorts the frame's vehicles by
// (lane, y, id) in O(n log n), and then each ego's eight slots are binary searches, O(log n).
// Holds a view of `frame`, which must outlive it. Immutable, so safe to share across threads.
class FrameNeighbours {
 public:
  explicit FrameNeighbours(absl::Span<const VehicleState> frame);

  // The neighbours of frame[ego_index] (which must be a valid index).
  Neighbours At(int ego_index, NeighbourMode mode) const;

 private:
  // The range of order_ holding `lane`, empty when no vehicle is in it.
  std::pair<int, int> LaneRange(int64_t lane) const;
  // Own-lane preceding and following of frame_[ref].
  void Around(int ref, NeighbourMode mode, int* preceding, int* following) const;
  // The vehicle of the lane range [begin, end) nearest to frame_[ego] by |Δy|, or kNoVehicle.
  int Nearest(int begin, int end, int ego) const;
  int IndexOf(int32_t id) const;

  absl::Span<const VehicleState> frame_;
  std::vector<int> order_;                      // frame indices sorted by (lane, y, id, index)
  std::vector<int> position_;                   // frame index → its place in order_
  std::vector<std::pair<int32_t, int>> by_id_;  // (id, index), sorted
};

// NotFound when `ego_id` is not in `frame`.
absl::StatusOr<Neighbours> FindNeighbours(absl::Span<const VehicleState> frame, int32_t ego_id,
                                          NeighbourMode mode);
// The same, for the ego at frame[ego_index] (which must be a valid index). A linear scan, O(n)
// for one ego: for every vehicle of a frame, FrameNeighbours gives the same slots in O(n log n).
Neighbours FindNeighboursAt(absl::Span<const VehicleState> frame, int ego_index,
                            NeighbourMode mode);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_SCENE_NEIGHBOURS_H_
