// Synthetic traffic for the tests: vehicles given as functions of the frame, rendered in any of
// the three NGSIM file shapes (Preceding/Following filled in geometrically) or as SUMO FCD, and
// written to temporary files.
#ifndef TRAJPRED_TESTS_TRACKS_SYNTHETIC_TRAFFIC_H_
#define TRAJPRED_TESTS_TRACKS_SYNTHETIC_TRAFFIC_H_

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "model/tracks/ngsim_reader.h"
#include "model/tracks/sumo_fcd_reader.h"

namespace trajpred::testing {

inline constexpr double kLaneWidthFt = 12;
// Centre of a lane's Local_X (lane 1 the leftmost).
inline double LaneCentre(int lane) { return kLaneWidthFt * (lane - 0.5); }

struct SyntheticVehicle {
  int32_t id = 0;
  int32_t first_frame = 0;
  int32_t last_frame = 0;
  std::function<int(int32_t)> lane;
  std::function<double(int32_t)> x;
  std::function<double(int32_t)> y;
};

// A vehicle staying in `lane`, at y0 + speed × (frame − first) ft.
SyntheticVehicle Straight(int32_t id, int lane, double y0, int32_t first, int32_t last,
                          double speed = 4);
// A vehicle driving at 4 ft/frame from y0 that moves from `from` to `to` at frame `change`
// (Local_X steps by one lane width there, so its divergence is 12 ft).
SyntheticVehicle Changer(int32_t id, int from, int to, int32_t change, double y0, int32_t first,
                         int32_t last);
// Every `spacing` ft from y0 in lanes lo..hi, ids from first_id, frames [first, last].
std::vector<SyntheticVehicle> Convoy(int32_t first_id, int lane_lo, int lane_hi, double y0,
                                     int count, double spacing, int32_t first, int32_t last);
// Frames 0–599: lanes 1–4 of 20 vehicles 50 ft apart, and one lane changer among them (id 500,
// lane 2 → 3 at frame 300).
std::vector<SyntheticVehicle> LaneChangeTraffic();

enum class Shape { kText, kPeriodCsv, kCombinedCsv };

struct RenderOptions {
  Shape shape = Shape::kPeriodCsv;
  int64_t start_time_ms = 1118846980000;
  std::string location = "us-101";
  bool crlf = false;
};

// Rows sorted by vehicle id, then frame.
std::string Render(const std::vector<SyntheticVehicle>& vehicles, const RenderOptions& options);

// Parses with the default options; fails the test on error.
TrackFile ParseOrDie(const std::string& text, const NgsimReadOptions& options = {});

inline constexpr double kMetresPerFoot = 0.3048;
// The vehicles as SUMO would write them on a corridor along +x whose median lies at
// y = median_y_m: every 0.1 s timestep from the first frame to the last, ids "veh<id>".
std::string RenderFcd(const std::vector<SyntheticVehicle>& vehicles, double median_y_m);
// The reader's options for that corridor: lanes of kLaneWidthFt, numbered as in the rendering.
SumoFcdOptions SyntheticSumoLanes(double median_y_m = 0);

// A path in the temporary directory; names carry the pid, since the release and sanitizer runs
// of a test may overlap.
std::string TempPath(const std::string& name);
// `bytes` written to TempPath(name); returns the path.
std::string WriteTemp(const std::string& name, const std::string& bytes);

}  // namespace trajpred::testing

#endif  // TRAJPRED_TESTS_TRACKS_SYNTHETIC_TRAFFIC_H_
