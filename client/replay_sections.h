// A corridor cut into sections along the road, each streamed on a SceneStream of its own
// (`trajpred-client replay --sections=N --halo_m=H`), and the check that the cut changes no
// answer.
//
// The corridor is the replayed frames' longitudinal extent (y, metres). Section k owns
// [lo + k·w, lo + (k+1)·w) for w = (hi − lo) / N (the last one also owns hi) and its stream
// carries every vehicle within H metres of that range: its span. Each vehicle's answer is taken
// from the section that owns it at that frame.
//
// A server answers a vehicle from what its stream has seen: the neighbour search over the
// stream's frame (unbounded in distance: model/scene/neighbours.h) and each vehicle's history
// from the stream's past frames (server/stream/stream_tracks.h). A section's answer for a vehicle
// it owns therefore equals the answer one stream over the whole corridor gives when each of the
// nine vehicles the search finds for it in the whole frame (the ego included; a subset of a frame
// holding them finds the same ones, slots 1/3/7/9 included, as those are the side-lane nearest's
// own neighbours) was within the section's span in every frame of the last kHaloWindowUs that
// carried it: then the section's stream holds the same samples of it as the whole stream for the
// 3 s history, and the last sample before a gap of at most 0.5 s that its interpolation reads.
// HaloCheck counts, frame by frame, the owned vehicles for which that does not hold: a halo too
// short shows as a count, not as silently different answers.
#ifndef TRAJPRED_CLIENT_REPLAY_SECTIONS_H_
#define TRAJPRED_CLIENT_REPLAY_SECTIONS_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/container/flat_hash_map.h"
#include "absl/status/statusor.h"
#include "absl/types/span.h"
#include "client/replay_predictions.h"
#include "client/replay_progress.h"
#include "client/replay_stream.h"
#include "client/replay_tally.h"
#include "model/dataset/pieces.h"
#include "model/scene/neighbours.h"
#include "model/tracks/frame_index.h"

namespace trajpred::client {

// How far back a vehicle must have stayed within a span: the model's 3 s history and the 0.5 s
// gap a history may interpolate across (the server's default max gap).
inline constexpr int64_t kHaloWindowUs = 3'500'000;

// The default --halo_m: the reach that decides an answer. In dense motorway traffic the farthest
// of the eight neighbours (a side lane's preceding or following, one gap beyond the side-lane
// nearest) is within about 75 m; its history lies behind it by the 3.5 s of kHaloWindowUs at
// motorway speed (36 m/s, 130 km/h: 126 m). 75 + 126 ≈ 200 m.
inline constexpr double kDefaultHaloMetres = 200;

class SectionPlan {
 public:
  // N ≥ 1 sections of [lo, hi] (lo ≤ hi, metres) with a halo of `halo` ≥ 0 metres.
  SectionPlan(int sections, double lo, double hi, double halo);

  // The extent of the vehicles of frames `range` of `frames`, in metres (y), cut into `sections`.
  // InvalidArgument when the range holds no vehicle.
  static absl::StatusOr<SectionPlan> ForFrames(const FrameIndex& frames, FrameRange range,
                                               int sections, double halo);

  int sections() const { return sections_; }
  double lo() const { return lo_; }
  double hi() const { return hi_; }
  double halo() const { return halo_; }

  // The section owning longitudinal position y (metres); positions beyond the corridor go to
  // the first or the last section.
  int Owner(double y) const;
  // Section k's span: its owned range widened by the halo, ends included; the first and the last
  // reach past the corridor's ends, as Owner does.
  double SpanFrom(int k) const;
  double SpanTo(int k) const;
  bool InSpan(int k, double y) const { return y >= SpanFrom(k) && y <= SpanTo(k); }
  // Section k's owned range.
  double OwnedLo(int k) const;
  double OwnedHi(int k) const;

 private:
  int sections_;
  double lo_;
  double hi_;
  double halo_;
  double width_;
};

// The vehicles of one frame for which the cut may change the answer, per frame in order.
class HaloCheck {
 public:
  explicit HaloCheck(const SectionPlan& plan) : plan_(plan) {}

  // The frame at time `time_us` (vehicles in metres, as streamed), after every earlier frame of
  // the replay: the owned vehicles whose nine vehicles were outside their section's span in a
  // frame of the last kHaloWindowUs (this one included). Frames must come in time order.
  // Allocates per frame (the search), not per vehicle once the vehicles are known. With `counted`
  // false the frame only updates the state (a frame no section answered).
  int64_t Check(absl::Span<const VehicleState> frame, int64_t time_us, bool counted = true);

  // Since construction: vehicle-frames checked and found outside; the first one found.
  int64_t checked() const { return checked_; }
  int64_t violations() const { return violations_; }
  int64_t first_violation_time_us() const { return first_time_us_; }
  int32_t first_violation_vehicle() const { return first_vehicle_; }

 private:
  const SectionPlan& plan_;
  absl::flat_hash_map<int32_t, int> dense_;  // vehicle id → its row of last_outside_
  // Per vehicle and section: the newest time the vehicle was in a frame but outside the span.
  std::vector<int64_t> last_outside_;
  std::vector<int> rows_;  // per vehicle of the current frame
  int64_t checked_ = 0;
  int64_t violations_ = 0;
  int64_t first_time_us_ = -1;
  int32_t first_vehicle_ = 0;
};

// How a replay in sections went, besides the tally of the merged results.
struct SectionsEnd {
  // Over the sections: the first status that is not OK (by section), the first results_status
  // that is not OK (the merge's included), the oldest newest_answered.
  StreamEnd end;
  std::vector<StreamEnd> sections;
  std::vector<int64_t> vehicles_sent;  // per section, over every frame written
  std::vector<int64_t> frames_sent;    // per section, over its streams
  // Frames answered by some sections and not others (skipped or lost by the others): their
  // merged result lacks those sections' vehicles.
  int64_t partial_frames = 0;
  // HaloCheck over every answered frame.
  int64_t halo_checked = 0;
  int64_t halo_violations = 0;
  int64_t first_violation_frame = -1;
  int32_t first_violation_vehicle = 0;
};

// Replays `options.frames` of `frames` in plan.sections() streams at once, section k's on
// targets[k] (ReplayStreamTo: each reconnects on its own), and merges their results frame by
// frame: a frame's merged result (sorted by vehicle id, as one stream's) is handed to `progress`,
// `tally` and `out` once every section has answered it or gone past it, with each vehicle's
// answer or incomplete entry from the section that owns it. Each section paces itself (in
// lockstep, on its own results). Errors: as ReplayStream's, the first section's refused stream.
absl::StatusOr<SectionsEnd> ReplaySections(const std::vector<StreamTarget>& targets,
                                           const FrameIndex& frames, const SectionPlan& plan,
                                           const StreamReplayOptions& options,
                                           ReplayProgress* progress, ReplayTally* tally,
                                           PredictionsWriter* out);

// The report's lines on the sections: the cut, per section its range, the vehicles sent per
// frame and the replicas its streams went to, the partly answered frames and the halo check.
std::string SectionsReport(const SectionPlan& plan, const SectionsEnd& end);

}  // namespace trajpred::client

#endif  // TRAJPRED_CLIENT_REPLAY_SECTIONS_H_
