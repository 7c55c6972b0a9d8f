// `trajpred dataset`: NGSIM and SUMO FCD files → a dataset file of split pieces and a JSON report.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "model/dataset/dataset_builder.h"
#include "model/dataset/dataset_file.h"
#include "model/dataset/provenance.h"
#include "train/commands.h"
#include "train/shared_flags.h"
#include "util/file_io.h"

ABSL_FLAG(std::string, report, "", "JSON report to write (counts, funnel, sources)");
ABSL_FLAG(std::string, frames, "",
          "bounds A-B on the current frame of a piece (either side may be empty: -540)");
ABSL_FLAG(std::string, egos, "lane-change",
          "lane-change (the paper's protocol) or all (every vehicle, see --stride)");
ABSL_FLAG(int32_t, stride, 10, "with --egos=all: one current frame in N (1 to 100000)");
ABSL_FLAG(std::string, split, "random",
          "random (the paper's: pieces 70/30) or vehicle (no ego on both sides)");
ABSL_FLAG(double, test_fraction, 0.3, "share of pieces in the test split, in [0, 1]");
ABSL_FLAG(std::string, neighbours, "geometric",
          "geometric (by Local_Y within lanes) or columns (NGSIM Preceding/Following)");
ABSL_FLAG(int32_t, min_neighbours, 8,
          "keep pieces with at least K of the 8 neighbour slots present (0 to 8); the others are "
          "empty slots in the piece's slot mask. 8, the paper's, needs all eight");
ABSL_FLAG(bool, strict, false,
          "stop at the first problem in the input instead of dropping the track");

namespace trajpred {
namespace {

using Json = nlohmann::ordered_json;

constexpr char kName[] = "dataset";

absl::Status ParseFrames(absl::string_view text, PieceOptions* pieces) {
  if (text.empty()) return absl::OkStatus();
  std::pair<absl::string_view, absl::string_view> ab =
      absl::StrSplit(text, absl::MaxSplits('-', 1));
  const bool has_dash = absl::StrContains(text, '-');
  if (!has_dash || (!ab.first.empty() && !absl::SimpleAtoi(ab.first, &pieces->first_frame)) ||
      (!ab.second.empty() && !absl::SimpleAtoi(ab.second, &pieces->last_frame)) ||
      pieces->first_frame > pieces->last_frame) {
    return absl::InvalidArgumentError(absl::StrCat("--frames '", text, "' is not A-B with A <= B"));
  }
  return absl::OkStatus();
}

// The flags' values as build options; an error is a usage error naming the flag.
absl::StatusOr<DatasetBuildOptions> OptionsFromFlags() {
  DatasetBuildOptions o;
  absl::StatusOr<std::set<int32_t>> lanes = ParseIntSet(absl::GetFlag(FLAGS_lanes));
  if (!lanes.ok())
    return absl::InvalidArgumentError(absl::StrCat("--lanes: ", lanes.status().message()));
  o.egos.lanes = *lanes;
  if (absl::Status s = ParseFrames(absl::GetFlag(FLAGS_frames), &o.pieces); !s.ok()) return s;
  const std::string egos = absl::GetFlag(FLAGS_egos);
  if (egos == "lane-change") {
    o.pieces.egos = EgoMode::kLaneChange;
  } else if (egos == "all") {
    o.pieces.egos = EgoMode::kEveryVehicle;
  } else {
    return absl::InvalidArgumentError(
        absl::StrCat("--egos must be lane-change or all, got '", egos, "'"));
  }
  const int32_t stride = absl::GetFlag(FLAGS_stride);
  if (stride < 1 || stride > 100000) {
    return absl::InvalidArgumentError(
        absl::StrCat("--stride must be between 1 and 100000, got ", stride));
  }
  o.pieces.stride = stride;
  const std::string split = absl::GetFlag(FLAGS_split);
  if (split == "random") {
    o.split = SplitMode::kRandom;
  } else if (split == "vehicle") {
    o.split = SplitMode::kVehicle;
  } else {
    return absl::InvalidArgumentError(
        absl::StrCat("--split must be random or vehicle, got '", split, "'"));
  }
  const double fraction = absl::GetFlag(FLAGS_test_fraction);
  if (!(fraction >= 0 && fraction <= 1)) {  // NaN fails both
    return absl::InvalidArgumentError(
        absl::StrCat("--test_fraction must be between 0 and 1, got ", fraction));
  }
  o.test_fraction = fraction;
  o.seed = absl::GetFlag(FLAGS_seed);
  const std::string neighbours = absl::GetFlag(FLAGS_neighbours);
  if (neighbours == "geometric") {
    o.pieces.neighbours = NeighbourMode::kGeometric;
  } else if (neighbours == "columns") {
    o.pieces.neighbours = NeighbourMode::kColumns;
  } else {
    return absl::InvalidArgumentError(
        absl::StrCat("--neighbours must be geometric or columns, got '", neighbours, "'"));
  }
  const int32_t min_neighbours = absl::GetFlag(FLAGS_min_neighbours);
  if (min_neighbours < 0 || min_neighbours > 8) {
    return absl::InvalidArgumentError(
        absl::StrCat("--min_neighbours must be between 0 and 8, got ", min_neighbours));
  }
  o.pieces.min_neighbours = min_neighbours;
  o.read.ngsim.location = absl::GetFlag(FLAGS_location);
  o.read.ngsim.strict = absl::GetFlag(FLAGS_strict);
  o.read.sumo.median_y_m = absl::GetFlag(FLAGS_sumo_median_y);
  if (!std::isfinite(o.read.sumo.median_y_m)) {
    return absl::InvalidArgumentError(
        absl::StrCat("--sumo_median_y must be finite, got ", o.read.sumo.median_y_m));
  }
  o.read.sumo.lane_width_m = absl::GetFlag(FLAGS_sumo_lane_width);
  if (!(o.read.sumo.lane_width_m >= 1 && o.read.sumo.lane_width_m <= 10)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "--sumo_lane_width must be between 1 and 10 m, got ", o.read.sumo.lane_width_m));
  }
  return o;
}

// The every-vehicle mode applies no criteria: its funnel is the vehicle count alone.
Json FunnelJson(const Funnel& f, EgoMode mode) {
  Json j = Json::object();
  const int steps = mode == EgoMode::kLaneChange ? kFunnelSteps : 1;
  for (int i = 0; i < steps; ++i) j[kFunnelStepNames[i]] = f.passed[i];
  return j;
}

Json CandidatesJson(const PieceStats& s) {
  Json by_present = Json::object();
  for (int k = 0; k < kSlots; ++k) by_present[absl::StrCat(k)] = s.kept_by_present[k];
  return Json{{"candidates", s.candidates},
              {"outside_frames", s.outside_frames},
              {"ego_history_short", s.ego_history_short},
              {"ego_future_short", s.ego_future_short},
              {"ego_lane_not_in_set", s.ego_lane_not_in_set},
              {"neighbour_missing", s.neighbour_missing},
              {"neighbour_history_short", s.neighbour_history_short},
              {"kept", s.kept},
              {"kept_by_present_neighbours", by_present},
              {"short_history_slots", s.short_history_slots}};
}

Json DisagreementJson(const PieceStats& s) {
  static const char* kSlotNames[kSlots] = {
      "1_left_following", "2_left_nearest",    "3_left_preceding", "4_own_following",  "5_ego",
      "6_own_preceding",  "7_right_following", "8_right_nearest",  "9_right_preceding"};
  Json per_slot = Json::object();
  for (int i = 0; i < kSlots; ++i) {
    if (i != kEgoSlot) per_slot[kSlotNames[i]] = s.slot_differs[i];
  }
  return Json{
      {"compared", s.compared}, {"any_slot_differs", s.any_slot_differs}, {"per_slot", per_slot}};
}

Json ReportJson(const DatasetBuild& build, EgoMode mode, double seconds) {
  const DatasetBuildReport& r = build.report;
  Json selected = Json::object();
  Json sources = Json::array();
  int64_t rejected = 0;
  for (const SourceSummary& s : r.sources) {
    Json ids = Json::array();
    Json egos = Json::array();
    for (const EgoSummary& e : s.egos) {
      if (e.lane_change_frame >= 0 || e.pieces > 0) ids.push_back(e.vehicle_id);
      egos.push_back({{"period", e.period},
                      {"vehicle_id", e.vehicle_id},
                      {"lane_change_frame", e.lane_change_frame},
                      {"pieces", e.pieces}});
    }
    selected[s.path] = ids;
    rejected += s.read.rows_rejected;
    sources.push_back({{"path", s.path},
                       {"sha256", s.sha256},
                       {"shape", TrackFileShapeName(s.read.shape)},
                       {"periods", s.periods},
                       {"data_lines", s.read.data_lines},
                       {"rows_accepted", s.read.rows_accepted},
                       {"rejected_rows", s.read.rows_rejected},
                       {"rows_other_location", s.read.rows_other_location},
                       {"dropped_vehicles", s.read.dropped_vehicles},
                       {"problem_counts", s.read.problem_counts},
                       {"problems", s.read.problems},
                       {"funnel", FunnelJson(s.funnel, mode)},
                       {"candidates", CandidatesJson(s.pieces)},
                       {"egos", egos}});
  }
  return Json{
      {"sha256", DatasetSha256(build.dataset)},
      {"selected_vehicles", selected},
      {"funnel", FunnelJson(r.funnel, mode)},
      {"pieces", build.dataset.size()},
      {"train", r.train},
      {"test", r.test},
      {"rejected_rows", rejected},
      {"candidates", CandidatesJson(r.pieces)},
      {"neighbour_disagreement", DisagreementJson(r.pieces)},
      {"options", build.dataset.options},
      {"seconds", {{"read", r.read_seconds}, {"extract", r.extract_seconds}, {"total", seconds}}},
      {"sources", sources}};
}

// Zero pieces is never a dataset anyone wants; most often the input is not NGSIM, or the frame
// or lane bounds exclude everything. The report says which.
std::string NoPiecesMessage(const std::vector<TrackInput>& inputs, const DatasetBuild& build,
                            const std::string& report) {
  int64_t rows = 0;
  for (const SourceSummary& s : build.report.sources) rows += s.read.rows_accepted;
  return absl::StrCat(
      "0 pieces from ",
      absl::StrJoin(inputs, ", ",
                    [](std::string* out, const TrackInput& input) { out->append(input.path); }),
      " (", rows, " rows accepted",
      rows == 0 ? ": is it a trajectory file of that kind?" : "; see --lanes, --frames, --egos",
      "); the report ", report, " has the counts; no dataset written");
}

// --ngsim and --sumo_fcd as one list of inputs, NGSIM's first.
absl::StatusOr<std::vector<TrackInput>> InputsFromFlags() {
  std::vector<TrackInput> inputs;
  for (const auto& [flag, format] : {std::make_pair("ngsim", TrackFormat::kNgsim),
                                     std::make_pair("sumo_fcd", TrackFormat::kSumoFcd)}) {
    const std::vector<std::string> paths =
        format == TrackFormat::kNgsim ? absl::GetFlag(FLAGS_ngsim) : absl::GetFlag(FLAGS_sumo_fcd);
    for (const std::string& path : paths) {
      if (path.empty()) {
        return absl::InvalidArgumentError(absl::StrCat("--", flag, " has an empty file name"));
      }
      inputs.push_back({path, format});
    }
  }
  if (inputs.empty()) {
    return absl::InvalidArgumentError("--ngsim or --sumo_fcd needs at least one file");
  }
  return inputs;
}

int Run(const std::vector<std::string>& args) {
  const auto start = std::chrono::steady_clock::now();
  if (int code; StrayArgument(kName, args, &code)) return code;
  const absl::StatusOr<std::vector<TrackInput>> inputs = InputsFromFlags();
  if (!inputs.ok()) return CommandUsageError(kName, inputs.status().message());
  const std::string out = absl::GetFlag(FLAGS_out), report_path = absl::GetFlag(FLAGS_report);
  if (out.empty()) return CommandUsageError(kName, "--out is required");
  if (report_path.empty()) return CommandUsageError(kName, "--report is required");
  absl::StatusOr<DatasetBuildOptions> options = OptionsFromFlags();
  if (!options.ok()) return CommandUsageError(kName, options.status().message());

  auto progress = [&](absl::string_view message) {
    const double t =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::fprintf(stderr, "[%7.2f s] %s\n", t, std::string(message).c_str());
  };
  absl::StatusOr<DatasetBuild> build = BuildDataset(*inputs, *options, progress);
  if (!build.ok()) return CommandFailure(kName, build.status().ToString());
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const std::string report = ReportJson(*build, options->pieces.egos, seconds).dump(1) + "\n";
  if (absl::Status s = WriteFileAtomically(report_path, report); !s.ok()) {
    return CommandFailure(kName, absl::StrCat("--report: ", s.message()));
  }
  if (build->dataset.size() == 0)
    return CommandFailure(kName, NoPiecesMessage(*inputs, *build, report_path));
  if (absl::Status s = WriteDatasetFile(out, build->dataset); !s.ok()) {
    return CommandFailure(kName, s.ToString());
  }
  progress(absl::StrCat(build->dataset.size(), " pieces (train ", build->report.train, ", test ",
                        build->report.test, ") written to ", out, ", SHA-256 ",
                        DatasetSha256(build->dataset)));
  return 0;
}

}  // namespace

Command DatasetCommand() {
  return {
      kName,
      "build a dataset of pieces from NGSIM or SUMO FCD files (docs/MODEL.md), with a JSON "
      "report",
      "usage: trajpred dataset --ngsim=FILE[,FILE...] and/or --sumo_fcd=FILE[,FILE...] "
      "--out=FILE --report=FILE [flags]\n"
      "Reads NGSIM or SUMO trajectories, selects egos, cuts pieces (8 neighbours' and the ego's 3 "
      "s "
      "history, the ego's 5 s future) and splits them into train and test.",
      {"ngsim", "sumo_fcd", "sumo_median_y", "sumo_lane_width", "out", "report", "lanes", "frames",
       "egos", "stride", "split", "test_fraction", "seed", "neighbours", "min_neighbours",
       "location", "strict"},
      Run};
}

}  // namespace trajpred
