// `trajpred dataset-stats`: what dataset files hold (model/dataset/piece_statistics.h): per file,
// for all its pieces and for each side of its split, the egos' speeds at the current frame and
// their lateral motion over the history, as Markdown on stdout and as JSON, beside the header's
// identity, sources and options.
#include <cmath>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "model/dataset/dataset_file.h"
#include "model/dataset/piece_statistics.h"
#include "model/dataset/provenance.h"
#include "train/commands.h"
#include "train/shared_flags.h"

namespace trajpred {
namespace {

using Json = nlohmann::ordered_json;

constexpr char kName[] = "dataset-stats";

// The shared NGSIM chunk's egos drive at 7.8–21.6 m/s (docs/RESULTS.md): the bands say how
// much of a dataset lies below, within and above the real traffic the shipped models know.
constexpr double kSpeedEdges[] = {8, 22};

struct Subset {
  const char* name;
  std::optional<Split> split;
};
constexpr Subset kSubsets[] = {
    {"all", std::nullopt}, {"train", Split::kTrain}, {"test", Split::kTest}};

std::string BandHeader(const SpeedBand& band) {
  if (std::isinf(band.low)) return absl::StrCat("< ", band.high, " m/s");
  if (std::isinf(band.high)) return absl::StrCat(">= ", band.low, " m/s");
  return absl::StrCat(band.low, "-", band.high, " m/s");
}

Json DistributionJson(const std::optional<Distribution>& d) {
  if (!d) return nullptr;
  return Json{{"mean", d->mean}, {"min", d->min}, {"p10", d->p10},
              {"p50", d->p50},   {"p90", d->p90}, {"max", d->max}};
}

Json StatisticsJson(const PieceStatistics& s) {
  Json bands = Json::array();
  for (const SpeedBandCount& b : s.speed_bands) {
    bands.push_back(
        {{"band", SpeedBandName(b.band)},
         {"pieces", b.pieces},
         {"share", s.pieces > 0 ? Json(static_cast<double>(b.pieces) / s.pieces) : Json(nullptr)}});
  }
  Json by_present = Json::object();
  for (int k = 0; k < kSlots; ++k) by_present[absl::StrCat(k)] = s.by_present_neighbours[k];
  return Json{{"pieces", s.pieces},
              {"egos", s.egos},
              {"by_present_neighbours", by_present},
              {"speed_m_s", DistributionJson(s.speed_ms)},
              {"speed_bands", bands},
              {"lateral_motion_ft", DistributionJson(s.lateral_motion_ft)}};
}

void MarkdownRow(std::string& md, const std::string& path, const char* subset,
                 const PieceStatistics& s) {
  absl::StrAppend(&md, "| ", path, " | ", subset, " | ", s.pieces, " | ", s.egos);
  if (!s.speed_ms) {
    for (size_t i = 0; i < 7 + s.speed_bands.size(); ++i) absl::StrAppend(&md, " | –");
    absl::StrAppend(&md, " |\n");
    return;
  }
  const Distribution& v = *s.speed_ms;
  absl::StrAppendFormat(&md, " | %.1f | %.1f | %.1f | %.1f | %.1f | %.1f", v.mean, v.min, v.p10,
                        v.p50, v.p90, v.max);
  for (const SpeedBandCount& b : s.speed_bands) {
    absl::StrAppendFormat(&md, " | %.0f%%", 100.0 * b.pieces / s.pieces);
  }
  absl::StrAppendFormat(&md, " | %.2f / %.2f |\n", s.lateral_motion_ft->p50,
                        s.lateral_motion_ft->p90);
}

int Run(const std::vector<std::string>& args) {
  if (int code; StrayArgument(kName, args, &code)) return code;
  const std::vector<std::string> paths = absl::GetFlag(FLAGS_datasets);
  if (paths.empty()) return CommandUsageError(kName, "--datasets needs at least one file");
  for (const std::string& path : paths) {
    if (path.empty()) return CommandUsageError(kName, "--datasets has an empty file name");
  }

  const std::vector<SpeedBand> bands = SpeedBandsBetween(kSpeedEdges);
  std::vector<std::string> columns = {"dataset", "subset", "pieces", "egos", "mean",
                                      "min",     "p10",    "median", "p90",  "max"};
  for (const SpeedBand& band : bands) columns.push_back(BandHeader(band));
  columns.push_back("lateral p50 / p90 (ft)");
  std::string md = absl::StrCat(
      "Ego speed at the current frame (m/s) and lateral motion over the 3 s history (ft)\n\n| ",
      absl::StrJoin(columns, " | "), " |\n|");
  for (size_t i = 0; i < columns.size(); ++i) absl::StrAppend(&md, "---|");
  absl::StrAppend(&md, "\n");

  std::string neighbours_md =
      "\nPieces by number of present neighbours (of the 8 neighbour slots)\n\n"
      "| dataset | subset | 0 | 1 | 2 | 3 | 4 | 5 | 6 | 7 | 8 |\n"
      "|---|---|---|---|---|---|---|---|---|---|---|\n";
  Json json = {{"speed_edges_m_s", kSpeedEdges}, {"datasets", Json::array()}};
  for (const std::string& path : paths) {
    absl::StatusOr<Dataset> d = ReadDatasetFile(path);
    if (!d.ok()) return CommandFailure(kName, d.status().message());
    Json sources = Json::array();
    for (const DatasetSource& s : d->sources) {
      sources.push_back({{"path", s.path}, {"sha256", s.sha256}});
    }
    Json subsets = Json::object();
    for (const Subset& subset : kSubsets) {
      const PieceStatistics s = ComputePieceStatistics(*d, subset.split, bands);
      MarkdownRow(md, path, subset.name, s);
      absl::StrAppend(&neighbours_md, "| ", path, " | ", subset.name, " | ",
                      absl::StrJoin(s.by_present_neighbours, " | "), " |\n");
      subsets[subset.name] = StatisticsJson(s);
    }
    json["datasets"].push_back({{"path", path},
                                {"pieces_sha256", DatasetSha256(*d)},
                                {"sources", sources},
                                {"options", d->options},
                                {"subsets", subsets}});
  }
  md += neighbours_md;
  if (absl::Status s = PrintMarkdownAndJson(md, json.dump(2)); !s.ok())
    return CommandFailure(kName, s.message());
  return 0;
}

}  // namespace

Command DatasetStatsCommand() {
  return {kName,
          "what dataset files hold: egos, their speeds and lateral motion, per side of the split",
          "usage: trajpred dataset-stats --datasets=A.tpds[,B.tpds...] [--json=FILE]\n"
          "Per file, for all its pieces and for its train and test sides: the pieces, the egos "
          "(vehicles with at least one piece), the ego's speed at the current frame (from its "
          "last two history points), its lateral motion over the 3 s history and the pieces by "
          "number of present neighbours, as Markdown "
          "and JSON (with the file's identity, sources and options).",
          {"datasets", "json"},
          Run};
}

}  // namespace trajpred
