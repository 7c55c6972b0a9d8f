// The reports `trajpred-client replay` and `score` print on stdout (README.md shows one):
//   replayed FILE frames A-B (N frames, S s of traffic) at rate R
//   elapsed …, results …, reconnects …, the models that answered, vehicles per predicted frame,
//   answer bytes per result, per-frame latency percentiles, the predictions file written,
// then the coverage table by lane (CoverageTable) and the RMSE table at 1–5 s, a row for the model
// and one for the fallback when it answered.
#ifndef TRAJPRED_CLIENT_REPLAY_REPORT_H_
#define TRAJPRED_CLIENT_REPLAY_REPORT_H_

#include <cstdint>
#include <string>

#include "absl/types/span.h"
#include "client/replay_input.h"
#include "client/replay_predictions.h"
#include "client/replay_rmse.h"
#include "client/replay_tally.h"
#include "model/tracks/ngsim_reader.h"

namespace trajpred::client {

// Nearest-rank percentiles of the per-frame latency, send to result, ms.
struct LatencyPercentiles {
  double p50 = 0;
  double p90 = 0;
  double p99 = 0;
  double max = 0;
};

// What the report says of a replay besides its tally.
struct ReplayRun {
  std::string input;  // the file replayed, as named
  FrameRange frames;
  std::string rate;  // --rate as given
  // The stream had a fallback model: its answers and the model's are then the vehicles with
  // their own 3 s history, which the coverage table adds.
  bool fallback = false;
  double elapsed_s = 0;
  LatencyPercentiles latency_ms;
  // The predictions file and the rows written to it; empty: none.
  std::string out;
  int64_t out_rows = 0;
};

// The replay's report, through the RMSE table (RmseTable), one line per "\n".
std::string ReplayReport(const ReplayRun& run, const ReplayTally& tally);

// A blank line, a line saying what the figures are, and a table of the model's answers against
// the vehicles of the answered frames, a row per lane and one for every lane; with
// `own_history`, also against the vehicles with their own 3 s history (model + fallback
// answers). Empty when the answered frames carried no vehicle.
std::string CoverageTable(const ReplayTally& tally, bool own_history);

// A blank line, the table's header (kRmseTableHeader), the model's row and, when it holds any
// prediction, the fallback's.
std::string RmseTable(const HorizonRmse& model, const HorizonRmse& fallback);

// `score`'s report: "scored PREDICTIONS: N predictions (model M, fallback F) against INPUT", then
// the RMSE table of `rows` against `recording`'s future, computed as the replay computed it.
std::string ScoreReport(const std::string& predictions, const std::string& input,
                        absl::Span<const PredictionRow> rows, const Recording& recording);

}  // namespace trajpred::client

#endif  // TRAJPRED_CLIENT_REPLAY_REPORT_H_
