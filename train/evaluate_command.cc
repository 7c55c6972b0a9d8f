// `trajpred evaluate`: the paper's table (RMSE in metres at 1–5 s on the test pieces) for one
// or more weights files and the constant-velocity baseline, overall and by lane-change phase,
// and, for datasets with empty slots or with the egos' lanes, by number of present neighbours
// and by lane, as Markdown on stdout and as JSON.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "model/core/predictor.h"
#include "model/dataset/dataset_file.h"
#include "model/kernels/isa.h"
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

// How far a file's answers in bf16 are from its answers in fp32, per predicted point (the
// distance between the two), over every piece of the dataset.
struct AgainstFp32 {
  size_t pieces = 0;
  double max_m = 0;
  double rms_m = 0;
};

struct Row {
  std::string model;  // architecture
  std::string file;   // empty for the baseline
  Evaluation eval;
  std::optional<size_t> in_sample;          // pieces whose ego the weights were trained on
  std::optional<AgainstFp32> against_fp32;  // with --precision=bf16
};

// Every piece of `data` predicted by `bf16` and by `fp32`, compared.
absl::StatusOr<AgainstFp32> CompareWithFp32(const Predictor& bf16, const Predictor& fp32,
                                            const Dataset& data,
                                            const std::vector<SlotMask>& masks) {
  std::vector<float> a(data.size() * kFutureFloats), b(a.size());
  if (absl::Status s = bf16.Predict(data.scenes, masks, absl::MakeSpan(a)); !s.ok()) return s;
  if (absl::Status s = fp32.Predict(data.scenes, masks, absl::MakeSpan(b)); !s.ok()) return s;
  AgainstFp32 d;
  d.pieces = data.size();
  double squares = 0;
  for (size_t i = 0; i < a.size(); i += kCoords) {
    const double dx = (static_cast<double>(a[i]) - b[i]) * kMetresPerFoot;
    const double dy = (static_cast<double>(a[i + 1]) - b[i + 1]) * kMetresPerFoot;
    const double squared = dx * dx + dy * dy;
    squares += squared;
    d.max_m = std::max(d.max_m, std::sqrt(squared));
  }
  const size_t points = a.size() / kCoords;
  d.rms_m = points == 0 ? 0 : std::sqrt(squares / static_cast<double>(points));
  return d;
}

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
  absl::StatusOr<Precision> precision = ParsePrecision(absl::GetFlag(FLAGS_precision));
  if (!precision.ok()) {
    return CommandUsageError(kName, absl::StrCat("--precision: ", precision.status().message()));
  }
  auto fail = [](const absl::Status& s) { return CommandFailure(kName, s.message()); };
  const Split split = subset == "test" ? Split::kTest : Split::kTrain;
  absl::StatusOr<Dataset> data = ReadDatasetFile(dataset_path);
  if (!data.ok()) return fail(data.status());
  const std::vector<SlotMask> masks = SlotMasksOf(*data);

  std::vector<Row> rows;
  for (const std::string& file : files) {
    absl::StatusOr<LoadedModel> model = LoadModelFile(file, *precision);
    if (!model.ok()) return fail(model.status());
    std::optional<AgainstFp32> against_fp32;
    if (*precision == Precision::kBf16) {
      absl::StatusOr<LoadedModel> fp32 = LoadModelFile(file);
      if (!fp32.ok()) return fail(fp32.status());
      absl::StatusOr<AgainstFp32> d =
          CompareWithFp32(*model->predictor, *fp32->predictor, *data, masks);
      if (!d.ok()) return fail(d.status());
      against_fp32 = *d;
    }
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
    rows.push_back(
        {std::string(ArchitectureName(model->architecture)), file, *e, *in_sample, against_fp32});
  }
  absl::StatusOr<Evaluation> baseline =
      Evaluate(*MakeConstantVelocityPredictor(), *data, split, masks);
  if (!baseline.ok()) return fail(baseline.status());
  rows.push_back({"constant_velocity", "", *baseline, std::nullopt, std::nullopt});

  std::string md =
      absl::StrCat("RMSE (m) on the ", subset, " pieces of ", dataset_path,
                   *precision == Precision::kBf16 ? ", the weights files in bf16" : "", "\n\n");
  MarkdownTable(md, rows, -1);
  if (*precision == Precision::kBf16) {
    absl::StrAppend(
        &md,
        "\nbf16 against fp32, the distance between the two answers' points over every "
        "piece of the dataset\n\n| model | pieces | max (m) | RMS (m) |\n|---|---|---|---|\n");
    for (const Row& r : rows) {
      if (!r.against_fp32) continue;
      absl::StrAppend(&md, "| ", r.model, " (", r.file, ") | ", r.against_fp32->pieces, " | ",
                      absl::StrFormat("%.4f", r.against_fp32->max_m), " | ",
                      absl::StrFormat("%.4f", r.against_fp32->rms_m), " |\n");
    }
  }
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
      entry["precision"] = std::string(PrecisionName(*precision));
      if (r.against_fp32) {
        entry["bf16_against_fp32"] = {{"pieces", r.against_fp32->pieces},
                                      {"max_m", r.against_fp32->max_m},
                                      {"rms_m", r.against_fp32->rms_m}};
      }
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
          "usage: trajpred evaluate --dataset=FILE [--weights=A.safetensors,B.safetensors] "
          "[--precision=fp32|bf16]\n"
          "RMSE in metres at 1-5 s of each weights file and of the constant-velocity baseline, "
          "overall, by phase of the lane change, by the ego's lane and (for datasets with empty "
          "slots, whose masks the models are given) by number of present neighbours, as "
          "Markdown and JSON. Warns, naming the "
          "count, when pieces have an ego a weights file was trained on (from its metadata). "
          "With --precision=bf16, the files run in bf16 and each file's answers are compared "
          "with its fp32 answers over every piece of the dataset (max and RMS distance).",
          {"dataset", "weights", "subset", "json", "precision"},
          Run};
}

}  // namespace trajpred
