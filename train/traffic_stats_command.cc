// `trajpred traffic-stats`: real (NGSIM) against simulated (SUMO FCD) traffic, distribution by
// distribution (model/traffic/traffic_stats.h): per measure the quantiles of both sides and the
// Kolmogorov–Smirnov and Wasserstein-1 distances between them, as Markdown and JSON.
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "model/dataset/dataset_builder.h"
#include "model/tracks/track_file.h"
#include "model/traffic/traffic_stats.h"
#include "train/commands.h"
#include "train/shared_flags.h"

ABSL_FLAG(std::string, real_frames, "",
          "traffic-stats: bounds A-B on the real side's frames (either side may be empty: -540, "
          "where the shared chunk's scene stops being complete)");
ABSL_FLAG(std::string, sim_frames, "",
          "traffic-stats: bounds A-B on the simulated side's frames (600- skips the first minute, "
          "while the corridor fills)");
ABSL_FLAG(std::string, real_road_m, "",
          "traffic-stats: bounds A-B in metres along the road (Local_Y) on the real side");
ABSL_FLAG(std::string, sim_road_m, "",
          "traffic-stats: bounds A-B in metres along the road (SUMO x) on the simulated side");

namespace trajpred {
namespace {

using Json = nlohmann::ordered_json;

constexpr char kName[] = "traffic-stats";
constexpr double kQuantiles[] = {0.05, 0.25, 0.5, 0.75, 0.95};

// "A-B", either side empty for unbounded; false when it is not that.
template <typename T>
bool ParseBounds(absl::string_view text, T* lo, T* hi) {
  if (text.empty()) return true;
  if (!absl::StrContains(text, '-')) return false;
  // A leading '-' is the empty lower bound: bounds are never negative here.
  std::pair<absl::string_view, absl::string_view> ab =
      absl::StrSplit(text, absl::MaxSplits('-', 1));
  auto parse = [](absl::string_view s, T* v) {
    if constexpr (std::is_same_v<T, double>) {
      return absl::SimpleAtod(s, v) && std::isfinite(*v);
    } else {
      return absl::SimpleAtoi(s, v);
    }
  };
  if (!ab.first.empty() && !parse(ab.first, lo)) return false;
  if (!ab.second.empty() && !parse(ab.second, hi)) return false;
  return *lo <= *hi;
}

struct Side {
  const char* name;
  TrackFormat format;
  std::vector<std::string> paths;
  TrafficStatsOptions options;
  TrafficSamples samples;
  Json sources;
};

absl::Status Read(const TrackReadOptions& read, Side* side) {
  for (const std::string& path : side->paths) {
    absl::StatusOr<TrackFile> file = ReadTrackFile({path, side->format}, read);
    if (!file.ok()) return file.status();
    for (const Recording& r : file->recordings) AddTrafficSamples(r, side->options, &side->samples);
    side->sources.push_back({{"path", path},
                             {"sha256", file->sha256},
                             {"rows_accepted", file->report.rows_accepted},
                             {"tracks_dropped", file->report.tracks_dropped}});
  }
  return absl::OkStatus();
}

Json SideJson(const Side& s) {
  Json measures = Json::object();
  for (TrafficMeasure m : kAllTrafficMeasures) {
    const std::vector<double>& v = s.samples.of(m);
    Json q = {{"n", v.size()}};
    for (double p : kQuantiles) {
      q[absl::StrCat("p", std::lround(100 * p))] = v.empty() ? Json(nullptr) : Json(Quantile(v, p));
    }
    double sum = 0;
    for (double x : v) sum += x;
    q["mean"] = v.empty() ? Json(nullptr) : Json(sum / v.size());
    measures[TrafficMeasureName(m)] = q;
  }
  const TrafficSamples& t = s.samples;
  return Json{{"sources", s.sources},
              {"rows", t.rows},
              {"vehicles", t.vehicles},
              {"lane_changes", t.lane_changes},
              {"vehicle_km", t.vehicle_km},
              {"lane_changes_per_vehicle_km",
               t.vehicle_km > 0 ? Json(t.lane_changes / t.vehicle_km) : Json(nullptr)},
              {"measures", measures}};
}

std::string Cell(const std::vector<double>& v, double p) {
  return v.empty() ? "–" : absl::StrFormat("%.2f", Quantile(v, p));
}

int Run(const std::vector<std::string>& args) {
  if (int code; StrayArgument(kName, args, &code)) return code;
  Side real{"real", TrackFormat::kNgsim, absl::GetFlag(FLAGS_ngsim), {}, {}, Json::array()};
  Side sim{"simulated", TrackFormat::kSumoFcd, absl::GetFlag(FLAGS_sumo_fcd), {},
           {},          Json::array()};
  if (real.paths.empty() || sim.paths.empty()) {
    return CommandUsageError(kName, "needs --ngsim (the real side) and --sumo_fcd (simulated)");
  }
  for (const Side* s : {&real, &sim}) {
    for (const std::string& p : s->paths) {
      if (p.empty()) return CommandUsageError(kName, "an input list has an empty file name");
    }
  }
  absl::StatusOr<std::set<int32_t>> lanes = ParseIntSet(absl::GetFlag(FLAGS_lanes));
  if (!lanes.ok()) {
    return CommandUsageError(kName, absl::StrCat("--lanes: ", lanes.status().message()));
  }
  const std::pair<Side*, const char*> frames[] = {{&real, "real"}, {&sim, "sim"}};
  for (const auto& [side, prefix] : frames) {
    TrafficStatsOptions& o = side->options;
    o.lanes = *lanes;
    const std::string f = absl::GetFlag(side == &real ? FLAGS_real_frames : FLAGS_sim_frames);
    if (!ParseBounds(f, &o.first_frame, &o.last_frame)) {
      return CommandUsageError(
          kName, absl::StrCat("--", prefix, "_frames '", f, "' is not A-B with A <= B"));
    }
    const std::string m = absl::GetFlag(side == &real ? FLAGS_real_road_m : FLAGS_sim_road_m);
    if (!ParseBounds(m, &o.first_y_m, &o.last_y_m)) {
      return CommandUsageError(
          kName, absl::StrCat("--", prefix, "_road_m '", m, "' is not A-B with A <= B"));
    }
  }
  TrackReadOptions read;
  read.ngsim.location = absl::GetFlag(FLAGS_location);
  read.sumo.median_y_m = absl::GetFlag(FLAGS_sumo_median_y);
  read.sumo.lane_width_m = absl::GetFlag(FLAGS_sumo_lane_width);
  for (Side* s : {&real, &sim}) {
    if (absl::Status st = Read(read, s); !st.ok()) return CommandFailure(kName, st.ToString());
    if (s->samples.rows == 0) {
      return CommandFailure(kName, absl::StrCat("no row of the ", s->name,
                                                " side lies in the lanes, frames and road given"));
    }
  }

  std::string md = absl::StrCat(
      "Traffic, real (", absl::StrJoin(real.paths, ", "), ") vs simulated (",
      absl::StrJoin(sim.paths, ", "),
      "): quantiles, Kolmogorov–Smirnov (KS) and Wasserstein-1 (W1, in the measure's unit)\n\n"
      "| measure | side | n | p5 | p25 | p50 | p75 | p95 | KS | W1 |\n"
      "|---|---|---|---|---|---|---|---|---|---|\n");
  Json distances = Json::object();
  for (TrafficMeasure m : kAllTrafficMeasures) {
    const std::vector<double>& a = real.samples.of(m);
    const std::vector<double>& b = sim.samples.of(m);
    const bool both = !a.empty() && !b.empty();
    const double ks = both ? KolmogorovSmirnov(a, b) : NAN;
    const double w1 = both ? Wasserstein1(a, b) : NAN;
    distances[TrafficMeasureName(m)] = {{"ks", both ? Json(ks) : Json(nullptr)},
                                        {"wasserstein1", both ? Json(w1) : Json(nullptr)}};
    for (const Side* s : {&real, &sim}) {
      const std::vector<double>& v = s->samples.of(m);
      absl::StrAppend(&md, "| ", s == &real ? TrafficMeasureName(m) : "", " | ", s->name, " | ",
                      v.size());
      for (double p : kQuantiles) absl::StrAppend(&md, " | ", Cell(v, p));
      if (s == &real) {
        absl::StrAppend(&md, " | | |\n");
      } else if (both) {
        absl::StrAppendFormat(&md, " | %.3f | %.3f |\n", ks, w1);
      } else {
        absl::StrAppend(&md, " | – | – |\n");
      }
    }
  }
  absl::StrAppend(&md,
                  "\n| side | vehicles | rows | lane changes | vehicle-km | per vehicle-km |\n"
                  "|---|---|---|---|---|---|\n");
  for (const Side* s : {&real, &sim}) {
    const TrafficSamples& t = s->samples;
    absl::StrAppendFormat(&md, "| %s | %d | %d | %d | %.1f | %.2f |\n", s->name, t.vehicles, t.rows,
                          t.lane_changes, t.vehicle_km,
                          t.vehicle_km > 0 ? t.lane_changes / t.vehicle_km : NAN);
  }
  const Json json = {{"lanes", absl::GetFlag(FLAGS_lanes)},
                     {"real_frames", absl::GetFlag(FLAGS_real_frames)},
                     {"sim_frames", absl::GetFlag(FLAGS_sim_frames)},
                     {"real_road_m", absl::GetFlag(FLAGS_real_road_m)},
                     {"sim_road_m", absl::GetFlag(FLAGS_sim_road_m)},
                     {"real", SideJson(real)},
                     {"simulated", SideJson(sim)},
                     {"distances", distances}};
  if (absl::Status s = PrintMarkdownAndJson(md, json.dump(2)); !s.ok()) {
    return CommandFailure(kName, s.message());
  }
  return 0;
}

}  // namespace

Command TrafficStatsCommand() {
  return {kName,
          "real (NGSIM) vs simulated (SUMO FCD) traffic: speed, acceleration, headway, lane "
          "changes, lane offset, neighbour occupancy, with KS and Wasserstein-1 distances",
          "usage: trajpred traffic-stats --ngsim=FILE[,FILE...] --sumo_fcd=FILE[,FILE...] "
          "[--lanes=1-5] [--real_frames=A-B] [--sim_frames=A-B] [--real_road_m=A-B] "
          "[--sim_road_m=A-B] [--json=FILE]\n"
          "Reads both sides' tracks the same way and samples every 10 Hz row in the lanes, "
          "frames and stretch of road given (docs/SUMO.md, \"Calibrating against the chunk\"): "
          "per measure the quantiles 5/25/50/75/95 of each side and the Kolmogorov-Smirnov and "
          "Wasserstein-1 distances between them, as Markdown and JSON.",
          {"ngsim", "sumo_fcd", "sumo_median_y", "sumo_lane_width", "lanes", "location",
           "real_frames", "sim_frames", "real_road_m", "sim_road_m", "json"},
          Run};
}

}  // namespace trajpred
