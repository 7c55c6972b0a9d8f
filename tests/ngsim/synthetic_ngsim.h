// Synthetic NGSIM traffic for the tests: vehicles given as functions of the frame, rendered in
// any of the three file shapes, with Preceding/Following filled in geometrically.
#ifndef TRAJPRED_TESTS_NGSIM_SYNTHETIC_NGSIM_H_
#define TRAJPRED_TESTS_NGSIM_SYNTHETIC_NGSIM_H_

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "model/ngsim/ngsim_reader.h"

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

enum class Shape { kText, kPeriodCsv, kCombinedCsv };

struct RenderOptions {
  Shape shape = Shape::kPeriodCsv;
  int64_t start_time_ms = 1118846980000;
  std::string location = "us-101";
  bool crlf = false;
};

// Rows sorted by vehicle id, then frame.
std::string Render(const std::vector<SyntheticVehicle>& vehicles, const RenderOptions& options);

std::string Gzip(const std::string& bytes);

// Parses with the default options; fails the test on error.
NgsimFile ParseOrDie(const std::string& text, const NgsimReadOptions& options = {});

}  // namespace trajpred::testing

#endif  // TRAJPRED_TESTS_NGSIM_SYNTHETIC_NGSIM_H_
