#include "server/stream/stream_tracks.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/string_view.h"

namespace trajpred::server {
namespace {

constexpr int64_t kGridStepUs = 200'000;  // the model's 0.2 s
constexpr int64_t kHistorySpanUs = kGridStepUs * (kHistoryPoints - 1);

std::string CoordinateProblem(double v) {
  if (std::isnan(v)) return "is NaN";
  if (std::isinf(v)) return "is infinite";
  if (std::fabs(v) > kStreamMaxAbsMetres) {
    return absl::StrCat("= ", v, " m is beyond ", kStreamMaxAbsMetres,
                        " m from the frame's origin");
  }
  return "";
}

// Why a grid history (metres) lies too far from `from` to be one neighbourhood, or "".
std::string FarPoint(const double* xy, const VehicleState& from, absl::string_view whose) {
  for (int k = 0; k < kHistoryPoints; ++k) {
    for (int c = 0; c < kCoords; ++c) {
      const double d = std::fabs(xy[2 * k + c] - (c == 0 ? from.x : from.y));
      if (d > kStreamMaxDistanceFromEgoMetres) {
        return absl::StrCat("history point ", k, " ", c == 0 ? "x" : "y", " is ", d, " m from ",
                            whose, " (at most ", kStreamMaxDistanceFromEgoMetres,
                            " m; mixed frames or units?)");
      }
    }
  }
  return "";
}

}  // namespace

absl::Status StreamTracks::Ingest(const StreamFrameIn& frame) {
  const std::string label = absl::StrCat("frame ", frame.frame_id);
  if (frame.time_us < -kStreamMaxAbsTimeUs || frame.time_us > kStreamMaxAbsTimeUs) {
    return absl::InvalidArgumentError(absl::StrCat(label, ": time_us ", frame.time_us,
                                                   " is beyond ±", kStreamMaxAbsTimeUs,
                                                   " µs (±31,700 years) from the clock's zero"));
  }
  if (started_ && frame.time_us <= last_time_) {
    return absl::InvalidArgumentError(absl::StrCat(
        label, ": time_us ", frame.time_us, frame.time_us == last_time_ ? " repeats" : " is before",
        " the previous frame's (frame ", last_frame_id_, " at ", last_time_,
        "); frame times must increase strictly"));
  }
  const int n = static_cast<int>(frame.vehicles.size());
  if (absl::Status s = CheckVehicleCount(frame.frame_id, n, options_.max_vehicles); !s.ok()) {
    return s;
  }
  std::vector<VehicleState> next;
  next.reserve(n);
  for (int i = 0; i < n; ++i) {
    const StreamObservation& v = frame.vehicles[i];
    const std::string who = absl::StrCat(label, ": vehicles[", i, "] (id ", v.id, ")");
    if (v.id <= 0) return absl::InvalidArgumentError(absl::StrCat(who, ": id must be > 0"));
    if (v.lane < 0) return absl::InvalidArgumentError(absl::StrCat(who, ": lane must be >= 0"));
    if (std::string p = CoordinateProblem(v.x); !p.empty())
      return absl::InvalidArgumentError(absl::StrCat(who, ": x ", p));
    if (std::string p = CoordinateProblem(v.y); !p.empty())
      return absl::InvalidArgumentError(absl::StrCat(who, ": y ", p));
    next.push_back(VehicleState{v.id, v.lane, v.x, v.y, 0, 0});
  }
  std::sort(next.begin(), next.end(),
            [](const VehicleState& a, const VehicleState& b) { return a.id < b.id; });
  for (int i = 1; i < n; ++i) {
    if (next[i].id == next[i - 1].id) {
      return absl::InvalidArgumentError(
          absl::StrCat(label, ": vehicle id ", next[i].id, " appears more than once"));
    }
  }
  // Accepted: only now is the state touched.
  started_ = true;
  last_time_ = frame.time_us;
  last_frame_id_ = frame.frame_id;
  const int64_t now = frame.time_us;
  for (const VehicleState& v : next) {
    Track& track = tracks_[v.id];
    track.samples.push_back(Sample{now, v.x, v.y});
    track.last_seen = now;
    // The oldest sample still needed is the last one at or before now − 3 s.
    while (track.samples.size() >= 2 && track.samples[1].t <= now - kHistorySpanUs) {
      track.samples.pop_front();
    }
    while (static_cast<int>(track.samples.size()) > options_.max_samples_per_vehicle) {
      track.samples.pop_front();
    }
  }
  frame_ = std::move(next);
  Forget(now);
  return absl::OkStatus();
}

absl::Status CheckVehicleCount(int64_t frame_id, int64_t vehicles, int max_vehicles) {
  if (vehicles <= max_vehicles) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrCat(
      "frame ", frame_id, ": ", vehicles, " vehicles is more than this server's limit of ",
      max_vehicles, " per frame (--stream_max_vehicles)"));
}

void StreamTracks::Forget(int64_t now) {
  for (auto it = tracks_.begin(); it != tracks_.end();) {
    it = it->second.last_seen < now - options_.forget_after_us ? tracks_.erase(it) : std::next(it);
  }
  const size_t limit = std::max<size_t>(options_.max_tracked, frame_.size());
  if (tracks_.size() <= limit) return;
  // The least recently seen go first; vehicles of the current frame were seen now and stay.
  std::vector<std::pair<int64_t, int32_t>> by_age;
  by_age.reserve(tracks_.size());
  for (const auto& [id, t] : tracks_) by_age.emplace_back(t.last_seen, id);
  std::sort(by_age.begin(), by_age.end());
  const size_t excess = tracks_.size() - limit;
  for (size_t i = 0; i < excess; ++i) {
    if (by_age[i].first == now) break;
    tracks_.erase(by_age[i].second);
  }
}

std::string StreamTracks::History(const Track& track, int64_t now, double* xy) const {
  const std::deque<Sample>& s = track.samples;
  if (s.empty() || s.back().t != now) return "not in the newest frame";
  size_t i = 0;  // s[i].t <= target < s[i + 1].t once found
  for (int k = 0; k < kHistoryPoints; ++k) {
    const int64_t target = now - kGridStepUs * (kHistoryPoints - 1 - k);
    if (target < s.front().t) {
      if (s.front().t - target > options_.jitter_us) {
        return absl::StrCat("seen for ", static_cast<double>(now - s.front().t) / 1e6,
                            " s of the 3 s history");
      }
      xy[2 * k] = s.front().x;
      xy[2 * k + 1] = s.front().y;
      continue;
    }
    while (i + 1 < s.size() && s[i + 1].t <= target) ++i;
    if (s[i].t == target || i + 1 == s.size()) {
      xy[2 * k] = s[i].x;
      xy[2 * k + 1] = s[i].y;
      continue;
    }
    const Sample& a = s[i];
    const Sample& b = s[i + 1];
    if (b.t - a.t > options_.max_gap_us) {
      return absl::StrCat("its history has a gap of ", static_cast<double>(b.t - a.t) / 1e6,
                          " s (at most ", static_cast<double>(options_.max_gap_us) / 1e6, " s)");
    }
    const double w = static_cast<double>(target - a.t) / static_cast<double>(b.t - a.t);
    xy[2 * k] = a.x + w * (b.x - a.x);
    xy[2 * k + 1] = a.y + w * (b.y - a.y);
  }
  return "";
}

StreamSnapshot StreamTracks::Snapshot() const {
  StreamSnapshot snap;
  snap.frame_id = last_frame_id_;
  snap.time_us = last_time_;
  snap.frame = frame_;
  const int n = static_cast<int>(frame_.size());
  snap.histories.resize(static_cast<size_t>(n) * kHistoryPoints * kCoords);
  snap.problems.resize(n);
  for (int i = 0; i < n; ++i) {
    double* h = snap.histories.data() + static_cast<size_t>(i) * kHistoryPoints * kCoords;
    snap.problems[i] = History(tracks_.at(frame_[i].id), last_time_, h);
    if (snap.problems[i].empty()) snap.problems[i] = FarPoint(h, frame_[i], "its own position now");
  }
  return snap;
}

StreamBatch BuildStreamBatch(const StreamSnapshot& snap, SlotUse use) {
  StreamBatch batch;
  batch.frame_id = snap.frame_id;
  batch.time_us = snap.time_us;
  const std::vector<VehicleState>& frame = snap.frame;
  const std::vector<double>& histories = snap.histories;
  const std::vector<std::string>& problems = snap.problems;
  const int n = static_cast<int>(frame.size());
  constexpr double kFeetPerMetre = 1.0 / kMetresPerFoot;
  auto history = [&](int vehicle) {
    return histories.data() + static_cast<size_t>(vehicle) * kHistoryPoints * kCoords;
  };
  auto write = [&](int slot, int vehicle, const VehicleState& ego, float* scene) {
    const double* h = history(vehicle);
    for (int k = 0; k < kHistoryPoints; ++k) {
      scene[SceneIndex(slot, k, 0)] = static_cast<float>((h[2 * k] - ego.x) * kFeetPerMetre);
      scene[SceneIndex(slot, k, 1)] = static_cast<float>((h[2 * k + 1] - ego.y) * kFeetPerMetre);
    }
  };
  auto slot_problem = [](int s, int32_t id, absl::string_view p) {
    return absl::StrCat("slot ", s + 1, " (", SlotName(s), ") vehicle ", id, ": ", p);
  };
  const FrameNeighbours search(frame);
  batch.vehicles.reserve(n);
  std::vector<std::array<int, kSlots>> neighbours;  // each vehicle's slots' frame indices
  neighbours.reserve(n);
  for (int i = 0; i < n; ++i) {
    const VehicleState& ego = frame[i];
    const Neighbours nb = search.At(i, NeighbourMode::kGeometric);
    StreamVehicleScene v;
    v.vehicle_id = ego.id;
    v.neighbour_ids = nb.ids;
    v.origin_x = ego.x;
    v.origin_y = ego.y;
    v.ego_history = problems[i].empty();
    if (use == SlotUse::kCompleteScenes) {
      std::vector<std::string> empty;
      for (int s = 0; s < kSlots; ++s) {
        if (nb.index[s] == kNoVehicle) empty.push_back(absl::StrCat(s + 1, " (", SlotName(s), ")"));
      }
      if (!empty.empty()) {
        v.reason = absl::StrCat(empty.size() == 1 ? "slot " : "slots ", absl::StrJoin(empty, ", "),
                                empty.size() == 1 ? " is" : " are", " empty");
      } else {
        for (int s = 0; s < kSlots && v.reason.empty(); ++s) {
          if (const std::string& p = problems[nb.index[s]]; !p.empty()) {
            v.reason = slot_problem(s, nb.ids[s], p);
          }
        }
        for (int s = 0; s < kSlots && v.reason.empty(); ++s) {
          if (std::string p = FarPoint(history(nb.index[s]), ego, "the ego's position now");
              !p.empty()) {
            v.reason = slot_problem(s, nb.ids[s], p);
          }
        }
      }
      if (v.reason.empty()) v.slot_mask = kAllSlots;
    } else if (!v.ego_history) {
      v.reason = slot_problem(kEgoSlot, ego.id, problems[i]);
    } else if (use == SlotUse::kEgoOnly) {
      v.slot_mask = SlotBit(kEgoSlot);
    } else {
      // A neighbour is present when its history is usable; the ego's was checked above.
      v.slot_mask = SlotBit(kEgoSlot);
      for (int s = 0; s < kSlots; ++s) {
        const int k = nb.index[s];
        if (s == kEgoSlot || k == kNoVehicle || !problems[k].empty()) continue;
        if (FarPoint(history(k), ego, "the ego's position now").empty()) v.slot_mask |= SlotBit(s);
      }
    }
    v.model_scene = v.reason.empty();
    const int at = static_cast<int>(batch.vehicles.size());
    if (v.model_scene) {
      batch.masks.push_back(v.slot_mask);
      batch.scene_of.push_back(at);
    } else if (v.ego_history) {
      batch.ego_scene_of.push_back(at);
    }
    neighbours.push_back(nb.index);
    batch.vehicles.push_back(std::move(v));
  }
  // The scenes are written once their count is known: a large frame's scenes (1,152 bytes each)
  // grown one at a time would be copied and their pages faulted in again at every doubling.
  // Empty slots stay zero: their values are never read, and zeros keep the batch defined.
  batch.scenes.assign(batch.scene_of.size() * kSceneFloats, 0.0f);
  for (size_t k = 0; k < batch.scene_of.size(); ++k) {
    const int i = batch.scene_of[k];
    for (int s = 0; s < kSlots; ++s) {
      if (SlotPresent(batch.masks[k], s)) {
        write(s, neighbours[i][s], frame[i], batch.scenes.data() + k * kSceneFloats);
      }
    }
  }
  batch.ego_scenes.assign(batch.ego_scene_of.size() * kSceneFloats, 0.0f);
  for (size_t k = 0; k < batch.ego_scene_of.size(); ++k) {
    const int i = batch.ego_scene_of[k];
    write(kEgoSlot, i, frame[i], batch.ego_scenes.data() + k * kSceneFloats);
  }
  return batch;
}

}  // namespace trajpred::server
