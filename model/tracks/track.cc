#include "model/tracks/track.h"

#include <algorithm>

namespace trajpred {

const char* TrackFileShapeName(TrackFileShape shape) {
  switch (shape) {
    case TrackFileShape::kNgsimText:
      return "headerless-text";
    case TrackFileShape::kNgsimPeriodCsv:
      return "period-csv";
    case TrackFileShape::kNgsimCombinedCsv:
      return "combined-csv";
    case TrackFileShape::kSumoFcd:
      return "sumo-fcd";
  }
  return "?";
}

const Track* Recording::FindTrack(int32_t vehicle_id) const {
  auto it = std::lower_bound(tracks.begin(), tracks.end(), vehicle_id,
                             [](const Track& t, int32_t id) { return t.vehicle_id < id; });
  return it != tracks.end() && it->vehicle_id == vehicle_id ? &*it : nullptr;
}

}  // namespace trajpred
