// Ego selection of docs/MODEL.md (the paper's lane-change protocol), criterion by criterion, with
// the funnel of how many vehicles pass each criterion in turn:
//   1. lanes: every row of the track is in the lane set (default the paper's text, 1–4);
//   2. Lane_ID changes exactly once;
//   3. the trajectory is longer than 1,000 ft (last Local_Y − first Local_Y);
//   4. Local_Y at the lane change (the first frame in the new lane) is within 300–1,900 ft;
//   5. max − min Local_X from 6 s before to 6 s after the change (clipped to the track) is
//      greater than 10 ft.
// Bounds 1,000 and 10 are strict (exactly 1,000 ft or 10 ft is rejected); 300–1,900 inclusive.
#ifndef TRAJPRED_MODEL_DATASET_EGO_SELECTION_H_
#define TRAJPRED_MODEL_DATASET_EGO_SELECTION_H_

#include <array>
#include <cstdint>
#include <set>
#include <string>
#include <vector>

#include "model/tracks/track.h"

namespace trajpred {

struct EgoCriteria {
  std::set<int32_t> lanes = {1, 2, 3, 4};
  double min_length_ft = 1000;
  double change_y_min_ft = 300;
  double change_y_max_ft = 1900;
  double min_divergence_ft = 10;
  int32_t divergence_half_window_frames = 60;
};

inline constexpr int kFunnelSteps = 6;
// "vehicles", then the name of each criterion above.
extern const std::array<const char*, kFunnelSteps> kFunnelStepNames;

struct Funnel {
  std::array<int64_t, kFunnelSteps> passed = {};
  Funnel& operator+=(const Funnel& other);
};

struct Ego {
  const Track* track = nullptr;
  int32_t lane_change_frame = -1;
};

// The frames at which the lane changes: the first frame of each new lane.
std::vector<int32_t> LaneChangeFrames(const Recording& recording, const Track& track);

std::vector<Ego> SelectLaneChangeEgos(const Recording& recording, const EgoCriteria& criteria,
                                      Funnel* funnel);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_DATASET_EGO_SELECTION_H_
