#include "model/scene/neighbours.h"

#include <algorithm>
#include <cmath>
#include <limits>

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

namespace {

// y order within a lane with NaN last, so that the sort has a strict weak order whatever it gets.
bool YBefore(double a, double b) {
  if (std::isnan(a) || std::isnan(b)) return !std::isnan(a) && std::isnan(b);
  return a < b;
}

}  // namespace

FrameNeighbours::FrameNeighbours(absl::Span<const VehicleState> frame) : frame_(frame) {
  const int n = static_cast<int>(frame.size());
  order_.resize(n);
  for (int i = 0; i < n; ++i) order_[i] = i;
  std::sort(order_.begin(), order_.end(), [&](int a, int b) {
    const VehicleState& u = frame[a];
    const VehicleState& v = frame[b];
    if (u.lane != v.lane) return u.lane < v.lane;
    if (YBefore(u.y, v.y)) return true;
    if (YBefore(v.y, u.y)) return false;
    return u.id != v.id ? u.id < v.id : a < b;
  });
  position_.resize(n);
  for (int p = 0; p < n; ++p) position_[order_[p]] = p;
  by_id_.reserve(n);
  for (int i = 0; i < n; ++i) by_id_.emplace_back(frame[i].id, i);
  std::sort(by_id_.begin(), by_id_.end());
}

std::pair<int, int> FrameNeighbours::LaneRange(int64_t lane) const {
  auto lane_of = [&](int i) { return static_cast<int64_t>(frame_[i].lane); };
  const auto begin =
      std::partition_point(order_.begin(), order_.end(), [&](int i) { return lane_of(i) < lane; });
  const auto end =
      std::partition_point(begin, order_.end(), [&](int i) { return lane_of(i) == lane; });
  return {static_cast<int>(begin - order_.begin()), static_cast<int>(end - order_.begin())};
}

int FrameNeighbours::IndexOf(int32_t id) const {
  if (id <= 0) return kNoVehicle;
  const auto it = std::lower_bound(by_id_.begin(), by_id_.end(),
                                   std::make_pair(id, std::numeric_limits<int>::min()));
  return it != by_id_.end() && it->first == id ? it->second : kNoVehicle;
}

void FrameNeighbours::Around(int ref, NeighbourMode mode, int* preceding, int* following) const {
  if (mode == NeighbourMode::kColumns) {
    *preceding = IndexOf(frame_[ref].preceding);
    *following = IndexOf(frame_[ref].following);
    return;
  }
  // The lane's order is (y, id) ascending: the next one is ahead, the previous one behind.
  const int p = position_[ref];
  const int n = static_cast<int>(order_.size());
  const int32_t lane = frame_[ref].lane;
  *preceding = p + 1 < n && frame_[order_[p + 1]].lane == lane ? order_[p + 1] : kNoVehicle;
  *following = p > 0 && frame_[order_[p - 1]].lane == lane ? order_[p - 1] : kNoVehicle;
}

int FrameNeighbours::Nearest(int begin, int end, int ego) const {
  const double e = frame_[ego].y;
  auto y = [&](int p) { return frame_[order_[p]].y; };
  auto id = [&](int p) { return frame_[order_[p]].id; };
  // The first place in [from, to) whose y is not before `bound`.
  auto first_not_before = [&](int from, int to, double bound) {
    int lo = from, hi = to;
    while (lo < hi) {
      const int mid = lo + (hi - lo) / 2;
      if (YBefore(y(mid), bound)) {
        lo = mid + 1;
      } else {
        hi = mid;
      }
    }
    return lo;
  };
  // The first place in [from, to) whose y is after `bound`.
  auto first_after = [&](int from, int to, double bound) {
    int lo = from, hi = to;
    while (lo < hi) {
      const int mid = lo + (hi - lo) / 2;
      if (!YBefore(bound, y(mid))) {
        lo = mid + 1;
      } else {
        hi = mid;
      }
    }
    return lo;
  };
  // |Δy| as the linear scan computes it grows (weakly) away from the ego on either side, so each
  // side's nearest is at its end next to the ego. Rounding can give distinct y the same |Δy|;
  // those tie and go to the smaller id, and the first of each group of equal y has the smallest
  // id of the group, so the walk visits one vehicle per distinct y that ties.
  const int split = first_not_before(begin, end, e);
  int best = kNoVehicle;
  double best_d = 0;
  auto consider = [&](int p) {
    const double d = std::abs(y(p) - e);
    if (best == kNoVehicle || d < best_d || (d == best_d && id(p) < frame_[best].id)) {
      best = order_[p];
      best_d = d;
    }
  };
  if (split < end && !std::isnan(y(split))) {
    const double d = std::abs(y(split) - e);
    for (int p = split; p < end && std::abs(y(p) - e) == d; p = first_after(p, end, y(p))) {
      consider(p);
    }
  }
  if (split > begin) {
    const double d = std::abs(y(split - 1) - e);
    for (int q = split; q > begin && std::abs(y(q - 1) - e) == d;) {
      q = first_not_before(begin, q, y(q - 1));
      consider(q);
    }
  }
  return best;
}

Neighbours FrameNeighbours::At(int ego, NeighbourMode mode) const {
  Neighbours out;
  out.index.fill(kNoVehicle);
  out.index[kEgoSlot] = ego;
  Around(ego, mode, &out.index[5], &out.index[3]);
  // Side lanes: row 0 is the left lane (lane − 1), row 2 the right lane (lane + 1).
  for (int row : {0, 2}) {
    const auto [begin, end] = LaneRange(int64_t{frame_[ego].lane} + (row == 0 ? -1 : 1));
    const int nearest = begin < end ? Nearest(begin, end, ego) : kNoVehicle;
    if (nearest == kNoVehicle) continue;
    out.index[row * 3 + 1] = nearest;
    Around(nearest, mode, &out.index[row * 3 + 2], &out.index[row * 3]);
  }
  for (int s = 0; s < kSlots; ++s) {
    out.ids[s] = out.index[s] == kNoVehicle ? kNoVehicle : frame_[out.index[s]].id;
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
