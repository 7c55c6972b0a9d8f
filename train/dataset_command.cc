// `trajpred dataset`: NGSIM files → a dataset file of split pieces and a JSON report.
#include <chrono>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "model/dataset/dataset_file.h"
#include "model/ngsim/dataset_builder.h"
#include "train/args.h"
#include "train/commands.h"

namespace trajpred {
namespace {

using Json = nlohmann::ordered_json;

const std::vector<FlagSpec>& Flags() {
  static const std::vector<FlagSpec> kFlags = {
      {"ngsim",
       "NGSIM file (.txt, .csv, combined .csv; gzip allowed); more may follow as bare words", "",
       true},
      {"out", "dataset file to write", ""},
      {"report", "JSON report to write", ""},
      {"lanes", "lane set for egos, e.g. 1-4 (the paper's text) or 1-5 (the main lanes)", "1-4"},
      {"frames", "bounds A-B on the current frame of a piece (either side may be empty)", ""},
      {"egos", "lane-change (the paper's protocol) or all (every vehicle, see --stride)",
       "lane-change"},
      {"stride", "with --egos all: one current frame in N", "10"},
      {"split", "random (the paper's: pieces 70/30) or vehicle (no ego on both sides)", "random"},
      {"test-fraction", "share of pieces in the test split", "0.3"},
      {"seed", "seed of the split", "1"},
      {"neighbours", "geometric (by Local_Y within lanes) or columns (NGSIM Preceding/Following)",
       "geometric"},
      {"location", "for combined CSVs: the Location to keep", "us-101"},
      {"strict", "stop at the first problem in the input instead of dropping the track", "", false,
       true},
      {"help", "print this help", "", false, true},
  };
  return kFlags;
}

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

absl::StatusOr<DatasetBuildOptions> OptionsFromArgs(const Args& args) {
  DatasetBuildOptions o;
  absl::StatusOr<std::set<int32_t>> lanes = ParseIntSet(args.Get("lanes"));
  if (!lanes.ok())
    return absl::InvalidArgumentError(absl::StrCat("--lanes: ", lanes.status().message()));
  o.egos.lanes = *lanes;
  if (absl::Status s = ParseFrames(args.Get("frames"), &o.pieces); !s.ok()) return s;
  const std::string egos = args.Get("egos");
  if (egos == "lane-change") {
    o.pieces.egos = EgoMode::kLaneChange;
  } else if (egos == "all") {
    o.pieces.egos = EgoMode::kEveryVehicle;
  } else {
    return absl::InvalidArgumentError(
        absl::StrCat("--egos must be lane-change or all, got '", egos, "'"));
  }
  absl::StatusOr<int64_t> stride = args.GetInt("stride");
  if (!stride.ok()) return stride.status();
  if (*stride < 1 || *stride > 100000)
    return absl::InvalidArgumentError("--stride must be 1 or more");
  o.pieces.stride = static_cast<int32_t>(*stride);
  const std::string split = args.Get("split");
  if (split == "random") {
    o.split = SplitMode::kRandom;
  } else if (split == "vehicle") {
    o.split = SplitMode::kVehicle;
  } else {
    return absl::InvalidArgumentError(
        absl::StrCat("--split must be random or vehicle, got '", split, "'"));
  }
  absl::StatusOr<double> fraction = args.GetDouble("test-fraction");
  if (!fraction.ok()) return fraction.status();
  if (!(*fraction >= 0 && *fraction <= 1))
    return absl::InvalidArgumentError("--test-fraction must be in [0, 1]");
  o.test_fraction = *fraction;
  uint64_t seed;
  if (!absl::SimpleAtoi(args.Get("seed"), &seed)) {
    return absl::InvalidArgumentError(
        absl::StrCat("--seed must be a non-negative integer, got '", args.Get("seed"), "'"));
  }
  o.seed = seed;
  const std::string neighbours = args.Get("neighbours");
  if (neighbours == "geometric") {
    o.pieces.neighbours = NeighbourMode::kGeometric;
  } else if (neighbours == "columns") {
    o.pieces.neighbours = NeighbourMode::kColumns;
  } else {
    return absl::InvalidArgumentError(
        absl::StrCat("--neighbours must be geometric or columns, got '", neighbours, "'"));
  }
  o.read.location = args.Get("location");
  o.read.strict = args.Get("strict") == "true";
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
  return Json{{"candidates", s.candidates},
              {"outside_frames", s.outside_frames},
              {"ego_history_short", s.ego_history_short},
              {"ego_future_short", s.ego_future_short},
              {"ego_lane_not_in_set", s.ego_lane_not_in_set},
              {"neighbour_missing", s.neighbour_missing},
              {"neighbour_history_short", s.neighbour_history_short},
              {"kept", s.kept}};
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
                       {"shape", NgsimShapeName(s.read.shape)},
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

}  // namespace

int DatasetCommand(int argc, char** argv, int first) {
  const auto start = std::chrono::steady_clock::now();
  absl::StatusOr<Args> args = Args::Parse(argc, argv, first, Flags());
  auto usage = [&](const std::string& error) {
    if (!error.empty()) std::fprintf(stderr, "trajpred dataset: %s\n", error.c_str());
    std::printf("usage: trajpred dataset --ngsim FILE... --out FILE --report FILE [flags]\n%s",
                Args::Usage(Flags()).c_str());
    return error.empty() ? 0 : 2;
  };
  if (!args.ok()) return usage(std::string(args.status().message()));
  if (args->Has("help")) return usage("");
  std::vector<std::string> inputs = args->GetAll("ngsim");
  for (const std::string& p : args->positionals()) inputs.push_back(p);
  if (inputs.empty()) return usage("--ngsim needs at least one file");
  if (args->Get("out").empty()) return usage("--out is required");
  if (args->Get("report").empty()) return usage("--report is required");
  absl::StatusOr<DatasetBuildOptions> options = OptionsFromArgs(*args);
  if (!options.ok()) return usage(std::string(options.status().message()));

  auto progress = [&](absl::string_view message) {
    const double t =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::fprintf(stderr, "[%7.2f s] %s\n", t, std::string(message).c_str());
  };
  absl::StatusOr<DatasetBuild> build = BuildDataset(inputs, *options, progress);
  if (!build.ok()) {
    std::fprintf(stderr, "trajpred dataset: %s\n", build.status().ToString().c_str());
    return 1;
  }
  if (absl::Status s = WriteDatasetFile(args->Get("out"), build->dataset); !s.ok()) {
    std::fprintf(stderr, "trajpred dataset: %s\n", s.ToString().c_str());
    return 1;
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const std::string report = ReportJson(*build, options->pieces.egos, seconds).dump(1) + "\n";
  std::ofstream out(args->Get("report"), std::ios::binary);
  if (!(out << report) || !out.flush()) {
    std::fprintf(stderr, "trajpred dataset: cannot write report '%s'\n",
                 args->Get("report").c_str());
    return 1;
  }
  progress(absl::StrCat(build->dataset.size(), " pieces (train ", build->report.train, ", test ",
                        build->report.test, ") written to ", args->Get("out")));
  return 0;
}

}  // namespace trajpred
