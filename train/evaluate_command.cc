// `trajpred evaluate`: the paper's table (RMSE in metres at 1–5 s on the test pieces) for one
// or more weights files and the constant-velocity baseline, overall and by lane-change phase,
// and, for datasets with empty slots or with the egos' lanes, by number of present neighbours
// and by lane, as Markdown on stdout and as JSON.
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "model/core/predictor.h"
#include "model/dataset/dataset_file.h"
#include "model/training/evaluation.h"
#include "model/weights/model_file.h"
#include "train/commands.h"
#include "train/in_sample.h"
#include "train/shared_flags.h"

ABSL_FLAG(std::string, subset, "test",
          "which side of the dataset's split to evaluate on: test or train");

namespace trajpred {
namespace {

constexpr char kName[] = "evaluate";

struct Row {
  std::string model;  // architecture
  std::string file;   // empty for the baseline
  Evaluation eval;
  std::optional<size_t> in_sample;  // pieces whose ego the weights were trained on
};

std::string Cell(double v) { return std::isnan(v) ? "–" : absl::StrFormat("%.4f", v); }

void MarkdownTable(std::string& out, const std::vector<Row>& rows, int phase) {
  absl::StrAppend(
      &out, "| model | pieces | 1 s | 2 s | 3 s | 4 s | 5 s |\n|---|---|---|---|---|---|---|\n");
  for (const Row& r : rows) {
    const Rmse& rmse = phase < 0 ? r.eval.all : r.eval.by_phase[phase];
    absl::StrAppend(&out, "| ", r.model, r.file.empty() ? "" : absl::StrCat(" (", r.file, ")"),
                    " | ", rmse.pieces);
    for (double v : rmse.metres) absl::StrAppend(&out, " | ", Cell(v));
    absl::StrAppend(&out, " |\n");
  }
}

// One table of every group (present neighbours, or lane) with pieces, each model a row in it.
void GroupedTable(std::string& out, const std::vector<Row>& rows, const char* group,
                  std::vector<std::pair<int32_t, const Rmse*>> (*groups)(const Row&)) {
  absl::StrAppend(&out, "| ", group,
                  " | pieces | model | 1 s | 2 s | 3 s | 4 s | 5 s |\n"
                  "|---|---|---|---|---|---|---|---|\n");
  const size_t n = groups(rows.front()).size();
  for (size_t g = 0; g < n; ++g) {
    for (const Row& r : rows) {
      const auto [key, rmse] = groups(r)[g];
      absl::StrAppend(&out, "| ", key, " | ", rmse->pieces, " | ", r.model,
                      r.file.empty() ? "" : absl::StrCat(" (", r.file, ")"));
      for (double v : rmse->metres) absl::StrAppend(&out, " | ", Cell(v));
      absl::StrAppend(&out, " |\n");
    }
  }
}

// The groups with pieces, most present neighbours first; the same for every row, since every
// model is evaluated on the same pieces with the same masks.
std::vector<std::pair<int32_t, const Rmse*>> ByNeighbours(const Row& r) {
  std::vector<std::pair<int32_t, const Rmse*>> out;
  for (int k = kSlots - 1; k >= 0; --k) {
    if (r.eval.by_neighbours[k].pieces > 0) out.push_back({k, &r.eval.by_neighbours[k]});
  }
  return out;
}

std::vector<std::pair<int32_t, const Rmse*>> ByLane(const Row& r) {
  std::vector<std::pair<int32_t, const Rmse*>> out;
  for (const auto& [lane, rmse] : r.eval.by_lane) out.push_back({lane, &rmse});
  return out;
}

nlohmann::json RmseJson(const Rmse& r) {
  nlohmann::json metres = nlohmann::json::array();
  for (double v : r.metres) metres.push_back(std::isnan(v) ? nlohmann::json() : nlohmann::json(v));
  return {{"pieces", r.pieces}, {"rmse_m", metres}};
}

int Run(const std::vector<std::string>& args) {
  if (int code; StrayArgument(kName, args, &code)) return code;
  const std::string dataset_path = absl::GetFlag(FLAGS_dataset);
  const std::vector<std::string> files = absl::GetFlag(FLAGS_weights);
  const std::string subset = absl::GetFlag(FLAGS_subset);
  if (dataset_path.empty()) return CommandUsageError(kName, "--dataset is required");
  if (subset != "test" && subset != "train") {
    return CommandUsageError(kName,
                             absl::StrCat("--subset must be test or train, got '", subset, "'"));
  }
  auto fail = [](const absl::Status& s) { return CommandFailure(kName, s.message()); };
  const Split split = subset == "test" ? Split::kTest : Split::kTrain;
  absl::StatusOr<Dataset> data = ReadDatasetFile(dataset_path);
  if (!data.ok()) return fail(data.status());
  const std::vector<SlotMask> masks = SlotMasksOf(*data);

  std::vector<Row> rows;
  for (const std::string& file : files) {
    absl::StatusOr<LoadedModel> model = LoadModelFile(file);
    if (!model.ok()) return fail(model.status());
    absl::StatusOr<Evaluation> e = Evaluate(*model->predictor, *data, split, masks);
    if (!e.ok()) return fail(e.status());
    const std::vector<size_t> pieces = PiecesOf(*data, split);
    absl::StatusOr<std::optional<size_t>> in_sample = CountInSample(model->metadata, *data, pieces);
    if (!in_sample.ok()) return fail(in_sample.status());
    if (const std::string message =
            InSampleMessage(file, *in_sample, pieces.size(), absl::StrCat(subset, " pieces"));
        !message.empty()) {
      std::fprintf(stderr, "trajpred evaluate: %s", message.c_str());
    }
    rows.push_back({std::string(ArchitectureName(model->architecture)), file, *e, *in_sample});
  }
  absl::StatusOr<Evaluation> baseline =
      Evaluate(*MakeConstantVelocityPredictor(), *data, split, masks);
  if (!baseline.ok()) return fail(baseline.status());
  rows.push_back({"constant_velocity", "", *baseline, std::nullopt});

  std::string md = absl::StrCat("RMSE (m) on the ", subset, " pieces of ", dataset_path, "\n\n");
  MarkdownTable(md, rows, -1);
  // Every row is evaluated on the same pieces: the baseline's counts are everyone's. A table of
  // dashes said nothing; a phase without pieces is named once, with why it has none.
  const Evaluation& counts = rows.back().eval;
  int empty_phases = 0;
  for (int ph = 0; ph < kPhases; ++ph) empty_phases += counts.by_phase[ph].pieces == 0;
  if (empty_phases == kPhases) {
    absl::StrAppend(&md, "\nNo table by lane-change phase: no ", subset,
                    " piece's ego changes lane (an every-vehicle dataset, or one without lane "
                    "changes).\n");
  } else {
    for (int ph = 0; ph < kPhases; ++ph) {
      absl::StrAppend(&md, "\nPhase: ", PhaseName(static_cast<Phase>(ph)), "\n\n");
      if (counts.by_phase[ph].pieces == 0) {
        absl::StrAppend(&md, "No ", subset, " piece is in this phase.\n");
      } else {
        MarkdownTable(md, rows, ph);
      }
    }
  }
  if (!masks.empty()) {
    absl::StrAppend(&md, "\nBy number of present neighbours (of the 8 neighbour slots)\n\n");
    GroupedTable(md, rows, "neighbours", ByNeighbours);
  }
  if (!rows.front().eval.by_lane.empty()) {
    absl::StrAppend(&md, "\nBy the ego's lane at the current frame\n\n");
    GroupedTable(md, rows, "lane", ByLane);
  } else {
    absl::StrAppend(&md,
                    "\nBy lane: none, the pieces do not record the ego's lane (dataset files of "
                    "version 1 did not; trajpred dataset writes it now)\n");
  }
  nlohmann::json json = {{"dataset", dataset_path},
                         {"subset", subset},
                         {"horizons_s", {1, 2, 3, 4, 5}},
                         {"models", nlohmann::json::array()}};
  for (const Row& r : rows) {
    nlohmann::json phases;
    for (int ph = 0; ph < kPhases; ++ph) {
      phases[PhaseName(static_cast<Phase>(ph))] = RmseJson(r.eval.by_phase[ph]);
    }
    nlohmann::json neighbours = nlohmann::json::object(), lanes = nlohmann::json::object();
    for (const auto& [k, rmse] : ByNeighbours(r)) neighbours[absl::StrCat(k)] = RmseJson(*rmse);
    for (const auto& [lane, rmse] : ByLane(r)) lanes[absl::StrCat(lane)] = RmseJson(*rmse);
    nlohmann::json entry = {{"model", r.model},
                            {"all", RmseJson(r.eval.all)},
                            {"by_phase", phases},
                            {"by_present_neighbours", neighbours},
                            {"by_lane", lanes}};
    if (!r.file.empty()) {
      entry["weights"] = r.file;
      entry["in_sample_pieces"] = r.in_sample ? nlohmann::json(*r.in_sample) : nlohmann::json();
    }
    json["models"].push_back(entry);
  }
  if (absl::Status s = PrintMarkdownAndJson(md, json.dump(2)); !s.ok()) return fail(s);
  return 0;
}

}  // namespace

Command EvaluateCommand() {
  return {kName,
          "RMSE table (1-5 s, by lane-change phase, neighbours, lane) of weights files and the "
          "baseline",
          "usage: trajpred evaluate --dataset=FILE [--weights=A.safetensors,B.safetensors]\n"
          "RMSE in metres at 1-5 s of each weights file and of the constant-velocity baseline, "
          "overall, by phase of the lane change, by the ego's lane and (for datasets with empty "
          "slots, whose masks the models are given) by number of present neighbours, as "
          "Markdown and JSON. Warns, naming the "
          "count, when pieces have an ego a weights file was trained on (from its metadata).",
          {"dataset", "weights", "subset", "json"},
          Run};
}

}  // namespace trajpred
