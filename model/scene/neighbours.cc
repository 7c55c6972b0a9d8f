#include "model/scene/neighbours.h"

#include <cmath>

#include "absl/strings/str_cat.h"

namespace trajpred {
namespace {

// Longitudinal order within a lane: by y, then by id.
bool Ahead(const VehicleState& a, const VehicleState& b) {
  return a.y != b.y ? a.y > b.y : a.id > b.id;
}

// The nearest vehicles ahead of and behind frame[ref] within its lane, by y.
void PrecedingFollowing(absl::Span<const VehicleState> frame, int ref, int* preceding,
                        int* following) {
  *preceding = kNoVehicle;
  *following = kNoVehicle;
  const VehicleState& r = frame[ref];
  for (int i = 0; i < static_cast<int>(frame.size()); ++i) {
    const VehicleState& v = frame[i];
    if (i == ref || v.lane != r.lane) continue;
    if (Ahead(v, r)) {
      if (*preceding == kNoVehicle || Ahead(frame[*preceding], v)) *preceding = i;
    } else if (*following == kNoVehicle || Ahead(v, frame[*following])) {
      *following = i;
    }
  }
}

int IndexOf(absl::Span<const VehicleState> frame, int32_t id) {
  if (id <= 0) return kNoVehicle;
  for (int i = 0; i < static_cast<int>(frame.size()); ++i) {
    if (frame[i].id == id) return i;
  }
  return kNoVehicle;
}

void Neighbourhood(absl::Span<const VehicleState> frame, int ref, NeighbourMode mode,
                   int* preceding, int* following) {
  if (mode == NeighbourMode::kGeometric) {
    PrecedingFollowing(frame, ref, preceding, following);
  } else {
    *preceding = IndexOf(frame, frame[ref].preceding);
    *following = IndexOf(frame, frame[ref].following);
  }
}

}  // namespace

int Neighbours::missing() const {
  int n = 0;
  for (int32_t id : ids) n += id == kNoVehicle;
  return n;
}

Neighbours FindNeighboursAt(absl::Span<const VehicleState> frame, int ego, NeighbourMode mode) {
  Neighbours out;
  out.index.fill(kNoVehicle);
  out.index[kEgoSlot] = ego;
  const VehicleState& e = frame[ego];
  Neighbourhood(frame, ego, mode, &out.index[5], &out.index[3]);
  // Side lanes: row 0 is the left lane (lane − 1), row 2 the right lane (lane + 1).
  for (int row : {0, 2}) {
    const int64_t lane = int64_t{e.lane} + (row == 0 ? -1 : 1);
    int nearest = kNoVehicle;
    double best = 0;
    for (int i = 0; i < static_cast<int>(frame.size()); ++i) {
      if (frame[i].lane != lane) continue;
      const double d = std::abs(frame[i].y - e.y);
      if (nearest == kNoVehicle || d < best || (d == best && frame[i].id < frame[nearest].id)) {
        nearest = i;
        best = d;
      }
    }
    if (nearest == kNoVehicle) continue;
    out.index[row * 3 + 1] = nearest;
    Neighbourhood(frame, nearest, mode, &out.index[row * 3 + 2], &out.index[row * 3]);
  }
  for (int s = 0; s < kSlots; ++s) {
    out.ids[s] = out.index[s] == kNoVehicle ? kNoVehicle : frame[out.index[s]].id;
  }
  return out;
}

absl::StatusOr<Neighbours> FindNeighbours(absl::Span<const VehicleState> frame, int32_t ego_id,
                                          NeighbourMode mode) {
  for (int i = 0; i < static_cast<int>(frame.size()); ++i) {
    if (frame[i].id == ego_id) return FindNeighboursAt(frame, i, mode);
  }
  return absl::NotFoundError(absl::StrCat("vehicle ", ego_id, " is not in the frame"));
}

}  // namespace trajpred
