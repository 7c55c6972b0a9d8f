// `trajpred evaluate`: the paper's table (RMSE in metres at 1–5 s on the test pieces) for one
// or more weights files and the constant-velocity baseline, overall and by lane-change phase,
// as Markdown on stdout and as JSON.
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "util/file_io.h"
#include "model/core/predictor.h"
#include "model/dataset/dataset_file.h"
#include "model/training/evaluation.h"
#include "model/weights/model_file.h"
#include "model/weights/safetensors.h"
#include "train/args.h"
#include "train/commands.h"

namespace trajpred {
namespace {

const std::vector<FlagSpec>& Flags() {
  static const std::vector<FlagSpec> kFlags = {
      {"dataset", "dataset file written by `trajpred dataset` (its test pieces are used)", ""},
      {"weights", "weights file; repeat it, or list more files as bare words", "", true},
      {"json", "write the JSON here instead of after the Markdown on stdout", ""},
      {"split", "test (default) or train", "test"},
      {"help", "print this help", "", false, true},
  };
  return kFlags;
}

struct Row {
  std::string model;  // architecture
  std::string file;   // empty for the baseline
  Evaluation eval;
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

nlohmann::json RmseJson(const Rmse& r) {
  nlohmann::json metres = nlohmann::json::array();
  for (double v : r.metres) metres.push_back(std::isnan(v) ? nlohmann::json() : nlohmann::json(v));
  return {{"pieces", r.pieces}, {"rmse_m", metres}};
}

}  // namespace

int EvaluateCommand(int argc, char** argv, int first) {
  absl::StatusOr<Args> args = Args::Parse(argc, argv, first, Flags());
  std::vector<std::string> files;
  if (args.ok()) {
    files = args->GetAll("weights");
    files.insert(files.end(), args->positionals().begin(), args->positionals().end());
  }
  const bool usage_error = !args.ok() || (!args->Has("help") && !args->Has("dataset"));
  if (usage_error || args->Has("help")) {
    if (!args.ok()) {
      std::fprintf(stderr, "trajpred evaluate: %s\n", std::string(args.status().message()).c_str());
    } else if (usage_error) {
      std::fprintf(stderr, "trajpred evaluate: --dataset is required\n");
    }
    std::printf("usage: trajpred evaluate --dataset FILE [--weights A.safetensors [B …]]\n%s",
                Args::Usage(Flags()).c_str());
    return usage_error ? 2 : 0;
  }
  auto fail = [](const absl::Status& s) {
    std::fprintf(stderr, "trajpred evaluate: %s\n", std::string(s.message()).c_str());
    return 1;
  };
  if (args->Get("split") != "test" && args->Get("split") != "train") {
    return fail(absl::InvalidArgumentError("--split must be test or train"));
  }
  const Split split = args->Get("split") == "test" ? Split::kTest : Split::kTrain;
  absl::StatusOr<Dataset> data = ReadDatasetFile(args->Get("dataset"));
  if (!data.ok()) return fail(data.status());

  std::vector<Row> rows;
  for (const std::string& file : files) {
    absl::StatusOr<LoadedModel> model = LoadModelFile(file);
    if (!model.ok()) return fail(model.status());
    absl::StatusOr<Evaluation> e = Evaluate(*model->predictor, *data, split);
    if (!e.ok()) return fail(e.status());
    rows.push_back({std::string(ArchitectureName(model->architecture)), file, *e});
  }
  absl::StatusOr<Evaluation> baseline = Evaluate(*MakeConstantVelocityPredictor(), *data, split);
  if (!baseline.ok()) return fail(baseline.status());
  rows.push_back({"constant_velocity", "", *baseline});

  std::string md = absl::StrCat("RMSE (m) on the ", args->Get("split"), " pieces of ",
                                args->Get("dataset"), "\n\n");
  MarkdownTable(md, rows, -1);
  for (int ph = 0; ph < kPhases; ++ph) {
    absl::StrAppend(&md, "\nPhase: ", PhaseName(static_cast<Phase>(ph)), "\n\n");
    MarkdownTable(md, rows, ph);
  }
  nlohmann::json json = {{"dataset", args->Get("dataset")},
                         {"split", args->Get("split")},
                         {"horizons_s", {1, 2, 3, 4, 5}},
                         {"models", nlohmann::json::array()}};
  for (const Row& r : rows) {
    nlohmann::json phases;
    for (int ph = 0; ph < kPhases; ++ph) {
      phases[PhaseName(static_cast<Phase>(ph))] = RmseJson(r.eval.by_phase[ph]);
    }
    nlohmann::json entry = {
        {"model", r.model}, {"all", RmseJson(r.eval.all)}, {"by_phase", phases}};
    if (!r.file.empty()) entry["weights"] = r.file;
    json["models"].push_back(entry);
  }
  std::fputs(md.c_str(), stdout);
  if (args->Has("json")) {
    if (absl::Status s = WriteFileAtomically(args->Get("json"), json.dump(2) + "\n"); !s.ok()) {
      return fail(s);
    }
  } else {
    std::printf("\n```json\n%s\n```\n", json.dump(2).c_str());
  }
  return 0;
}

}  // namespace trajpred
