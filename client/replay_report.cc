#include "client/replay_report.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/replay_frames.h"

namespace trajpred::client {
namespace {

// Mean, min and max of one per-frame count; zeros when no frame was answered.
struct Spread {
  double mean = 0;
  int64_t min = 0;
  int64_t max = 0;
};

Spread SpreadOf(const std::vector<FrameCounts>& frames, int64_t FrameCounts::*count) {
  Spread s;
  if (frames.empty()) return s;
  int64_t sum = 0;
  s.min = frames.front().*count;
  s.max = s.min;
  for (const FrameCounts& f : frames) {
    sum += f.*count;
    s.min = std::min(s.min, f.*count);
    s.max = std::max(s.max, f.*count);
  }
  s.mean = static_cast<double>(sum) / static_cast<double>(frames.size());
  return s;
}

// "40.9 %" of `whole`; "-" when it is 0.
std::string Percent(int64_t part, int64_t whole) {
  if (whole == 0) return "-";
  return absl::StrFormat("%.1f %%", 100.0 * static_cast<double>(part) / static_cast<double>(whole));
}

void AppendBreaks(const std::vector<StreamBreak>& breaks, std::string* out) {
  int64_t lost = 0;
  for (const StreamBreak& b : breaks) lost += b.lost;
  absl::StrAppendFormat(out, "reconnects %d, frames lost %d (sent, never answered)\n",
                        breaks.size(), lost);
  for (const StreamBreak& b : breaks) {
    const std::string whose = b.section < 0 ? "" : absl::StrCat("section ", b.section, "'s ");
    absl::StrAppendFormat(out,
                          "  %sstream ended after frame %d (%s): %d frames lost; tracks restart on "
                          "the next replica (3 s of history before predictions resume): ",
                          whose, b.after_frame, b.why, b.lost);
    if (b.resumed_at < 0) {
      absl::StrAppend(out, "no prediction since\n");
    } else {
      absl::StrAppendFormat(out, "predictions resumed at frame %d, %d frames later\n", b.resumed_at,
                            b.resumed_at - b.after_frame);
    }
  }
}

}  // namespace

std::string ReplayReport(const ReplayRun& run, const ReplayTally& tally) {
  const int64_t total = run.frames.size();
  const double elapsed = run.elapsed_s;
  const int64_t predicted = tally.results() - tally.errors();
  std::string out = absl::StrFormat(
      "replayed %s frames %d-%d (%d frames, %.0f s of traffic) at rate %s\n", run.input,
      run.frames.first, run.frames.last, total, total * kNgsimFrameUs / 1e6, run.rate);
  absl::StrAppendFormat(
      &out, "elapsed %.2f s: %.1f frames/s sent, %.1f frames/s predicted (%.1fx real time)\n",
      elapsed, total / elapsed, predicted / elapsed, predicted / elapsed * kNgsimFrameUs / 1e6);
  absl::StrAppendFormat(&out, "results %d, skipped by the server %d, frame errors %d\n",
                        tally.results(), tally.skipped(), tally.errors());
  if (!tally.first_error().empty()) {
    absl::StrAppend(&out, "first frame error: ", tally.first_error(), "\n");
  }
  if (!tally.breaks().empty()) AppendBreaks(tally.breaks(), &out);
  for (const auto& [model, frames] : tally.models()) {
    absl::StrAppendFormat(&out, "model %s: %d frames\n", model, frames);
  }
  const Spread model = SpreadOf(tally.frames(), &FrameCounts::model);
  const Spread incomplete = SpreadOf(tally.frames(), &FrameCounts::incomplete);
  absl::StrAppendFormat(&out,
                        "vehicles per predicted frame: model %.1f (min %d, max %d), incomplete "
                        "%.1f, fallback total %d\n",
                        model.mean, model.min, model.max, incomplete.mean, tally.fallback());
  const double per_result = 1.0 / static_cast<double>(std::max<int64_t>(tally.results(), 1));
  const AnswerBytes& bytes = tally.answer_bytes();
  absl::StrAppendFormat(&out, "answer bytes per result: %.0f (predictions %.0f, incomplete %.0f)\n",
                        static_cast<double>(bytes.total) * per_result,
                        static_cast<double>(bytes.predictions) * per_result,
                        static_cast<double>(bytes.incomplete) * per_result);
  absl::StrAppendFormat(
      &out, "per-frame latency (send -> result) ms: p50 %.2f p90 %.2f p99 %.2f max %.2f\n",
      run.latency_ms.p50, run.latency_ms.p90, run.latency_ms.p99, run.latency_ms.max);
  if (!run.out.empty()) {
    absl::StrAppendFormat(&out, "wrote %d predictions to %s\n", run.out_rows, run.out);
  }
  absl::StrAppend(&out, CoverageTable(tally, run.fallback),
                  RmseTable(tally.model_rmse(), tally.fallback_rmse()));
  return out;
}

std::string CoverageTable(const ReplayTally& tally, bool own_history) {
  const LaneCoverage all = tally.coverage();
  if (all.vehicles == 0) return "";
  std::string table =
      own_history
          ? "\ncoverage: model answers / vehicles of the answered frames, and / vehicles with "
            "their own 3 s history (model + fallback answers):\n"
            "| lane | vehicles | model | model / vehicles | own history | model / own history "
            "|\n|---|---|---|---|---|---|\n"
          : "\ncoverage: model answers / vehicles of the answered frames (a --fallback_model "
            "also counts the vehicles with their own 3 s history):\n"
            "| lane | vehicles | model | model / vehicles |\n|---|---|---|---|\n";
  auto row = [&](const std::string& lane, const LaneCoverage& c) {
    absl::StrAppendFormat(&table, "| %s | %d | %d | %s |", lane, c.vehicles, c.model,
                          Percent(c.model, c.vehicles));
    if (own_history) {
      absl::StrAppendFormat(&table, " %d | %s |", c.model + c.fallback,
                            Percent(c.model, c.model + c.fallback));
    }
    absl::StrAppend(&table, "\n");
  };
  for (const auto& [lane, c] : tally.lanes()) row(absl::StrCat(lane), c);
  row("all", all);
  return table;
}

std::string RmseTable(const HorizonRmse& model, const HorizonRmse& fallback) {
  std::string table = absl::StrCat("\n", kRmseTableHeader, model.Row("model"), "\n");
  if (fallback.n() > 0) absl::StrAppend(&table, fallback.Row("fallback"), "\n");
  return table;
}

std::string ScoreReport(const std::string& predictions, const std::string& input,
                        absl::Span<const PredictionRow> rows, const Recording& recording) {
  HorizonRmse model_rmse;
  HorizonRmse fallback_rmse;
  int64_t fallback = 0;
  for (const PredictionRow& row : rows) {
    fallback += row.fallback;
    (row.fallback ? fallback_rmse : model_rmse).Add(recording, row.vehicle, row.frame, row.future);
  }
  const int64_t n = static_cast<int64_t>(rows.size());
  return absl::StrCat(
      absl::StrFormat("scored %s: %d predictions (model %d, fallback %d) against %s\n", predictions,
                      n, n - fallback, fallback, input),
      RmseTable(model_rmse, fallback_rmse));
}

}  // namespace trajpred::client
