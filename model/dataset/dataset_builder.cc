#include "model/dataset/dataset_builder.h"

#include <algorithm>
#include <chrono>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "model/dataset/provenance.h"
#include "util/decimal.h"

namespace trajpred {
namespace {

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// The options a dataset records: enough, with its sources, to rebuild it by `trajpred dataset`.
std::map<std::string, std::string> DescribeOptions(const DatasetBuildOptions& o,
                                                   const std::vector<TrackInput>& inputs,
                                                   bool sumo) {
  std::map<std::string, std::string> d;
  d["builder"] = "trajpred dataset";
  d["lanes"] = FormatIntSet(o.egos.lanes);
  d["frames"] =
      absl::StrCat(o.pieces.first_frame == INT32_MIN ? "" : absl::StrCat(o.pieces.first_frame), "-",
                   o.pieces.last_frame == INT32_MAX ? "" : absl::StrCat(o.pieces.last_frame));
  d["egos"] = o.pieces.egos == EgoMode::kLaneChange ? "lane-change" : "all";
  d["stride"] = absl::StrCat(o.pieces.stride);
  d["half_window_frames"] = absl::StrCat(o.pieces.half_window_frames);
  d["min_neighbours"] = absl::StrCat(o.pieces.min_neighbours);
  d["neighbours"] = o.pieces.neighbours == NeighbourMode::kGeometric ? "geometric" : "columns";
  d["split"] = o.split == SplitMode::kRandom ? "random" : "vehicle";
  d["seed"] = absl::StrCat(o.seed);
  d["test_fraction"] = ExactDecimal(o.test_fraction);
  d["strict"] = o.read.ngsim.strict ? "true" : "false";
  d["location"] = o.read.ngsim.location;
  if (sumo) {
    d["sumo_median_y_m"] = ExactDecimal(o.read.sumo.median_y_m);
    d["sumo_lane_width_m"] = ExactDecimal(o.read.sumo.lane_width_m);
    // The format of each source, in the sources' order: a file's name does not tell it.
    d["source_formats"] = absl::StrJoin(inputs, ",", [](std::string* out, const TrackInput& in) {
      out->append(in.format == TrackFormat::kSumoFcd ? "sumo_fcd" : "ngsim");
    });
  }
  d["units"] = "ft";
  return d;
}

}  // namespace

absl::StatusOr<std::set<int32_t>> ParseIntSet(absl::string_view text) {
  std::set<int32_t> out;
  for (absl::string_view part : absl::StrSplit(text, ',')) {
    std::pair<absl::string_view, absl::string_view> range =
        absl::StrSplit(part, absl::MaxSplits('-', 1));
    int32_t lo, hi;
    if (!absl::SimpleAtoi(range.first, &lo) ||
        !absl::SimpleAtoi(
            range.second.empty() && !absl::StrContains(part, '-') ? range.first : range.second,
            &hi) ||
        lo <= 0 || hi < lo || hi - lo > 1000) {
      return absl::InvalidArgumentError(
          absl::StrCat("'", text, "' is not a set of positive integers like 1-4 or 1,2,5"));
    }
    for (int32_t v = lo; v <= hi; ++v) out.insert(v);
  }
  return out;
}

std::string FormatIntSet(const std::set<int32_t>& values) {
  std::vector<std::string> parts;
  for (auto it = values.begin(); it != values.end();) {
    int32_t lo = *it, hi = *it;
    ++it;
    while (it != values.end() && *it == hi + 1) hi = *it++;
    parts.push_back(lo == hi ? absl::StrCat(lo) : absl::StrCat(lo, "-", hi));
  }
  return absl::StrJoin(parts, ",");
}

absl::StatusOr<DatasetBuild> BuildDataset(const std::vector<TrackInput>& inputs,
                                          const DatasetBuildOptions& options_in,
                                          const std::function<void(absl::string_view)>& progress) {
  DatasetBuildOptions options = options_in;
  options.pieces.lanes = options.egos.lanes;
  options.read.sumo.strict = options.read.ngsim.strict;
  const bool sumo = std::any_of(inputs.begin(), inputs.end(), [](const TrackInput& input) {
    return input.format == TrackFormat::kSumoFcd;
  });
  if (sumo && options.pieces.neighbours == NeighbourMode::kColumns) {
    return absl::InvalidArgumentError(
        "the columns neighbour mode needs NGSIM's Preceding/Following columns, which SUMO FCD "
        "input has not: use the geometric mode");
  }
  if (options.pieces.min_neighbours < 0 || options.pieces.min_neighbours > kSlots - 1) {
    return absl::InvalidArgumentError(absl::StrCat("min_neighbours must be between 0 and 8, got ",
                                                   options.pieces.min_neighbours));
  }
  auto say = [&](absl::string_view message) {
    if (progress) progress(message);
  };
  DatasetBuild build;
  Dataset& dataset = build.dataset;
  DatasetBuildReport& report = build.report;
  dataset.options = DescribeOptions(options, inputs, sumo);

  for (size_t s = 0; s < inputs.size(); ++s) {
    const std::string& path = inputs[s].path;
    const auto read_start = std::chrono::steady_clock::now();
    say(absl::StrCat("reading ", path));
    absl::StatusOr<TrackFile> track_file = ReadTrackFile(inputs[s], options.read);
    if (!track_file.ok()) return track_file.status();
    SourceSummary summary;
    summary.path = RecordedPath(path);
    summary.sha256 = std::move(track_file->sha256);
    const TrackFile* file = &*track_file;
    summary.read = file->report;
    summary.periods = static_cast<int>(file->recordings.size());
    const double read_seconds = SecondsSince(read_start);
    report.read_seconds += read_seconds;
    say(absl::StrCat(path, ": ", TrackFileShapeName(summary.read.shape), ", ",
                     summary.read.rows_accepted, " rows in ", summary.periods, " period(s), ",
                     summary.read.rows_rejected, " rejected, ", summary.read.rows_other_location,
                     " of other locations (", absl::StrFormat("%.2f", read_seconds), " s)"));

    const auto extract_start = std::chrono::steady_clock::now();
    for (size_t p = 0; p < file->recordings.size(); ++p) {
      const Recording& rec = file->recordings[p];
      std::vector<Ego> egos;
      if (options.pieces.egos == EgoMode::kLaneChange) {
        egos = SelectLaneChangeEgos(rec, options.egos, &summary.funnel);
      } else {
        for (const Track& t : rec.tracks) egos.push_back({&t, -1});
        summary.funnel.passed[0] += static_cast<int64_t>(rec.tracks.size());  // no criteria
      }
      const FrameIndex frames(rec);
      std::vector<int64_t> per_ego;
      const size_t before = dataset.size();
      ExtractPieces(rec, frames, egos, options.pieces, static_cast<uint32_t>(s),
                    static_cast<int32_t>(p), &dataset, &summary.pieces, &per_ego);
      for (size_t e = 0; e < egos.size(); ++e) {
        summary.egos.push_back({static_cast<int32_t>(p), egos[e].track->vehicle_id,
                                egos[e].lane_change_frame, per_ego[e]});
      }
      say(absl::StrCat(path, " period ", p + 1, "/", file->recordings.size(), ": ", egos.size(),
                       " egos, ", dataset.size() - before, " pieces"));
    }
    report.extract_seconds += SecondsSince(extract_start);
    report.funnel += summary.funnel;
    report.pieces += summary.pieces;
    dataset.sources.push_back({summary.path, summary.sha256});
    report.sources.push_back(std::move(summary));
  }
  AssignSplit(options.split, options.seed, options.test_fraction, &dataset.pieces);
  for (const PieceInfo& p : dataset.pieces)
    (p.split == Split::kTrain ? report.train : report.test)++;
  return build;
}

}  // namespace trajpred
