#include "client/replay_report.h"

#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/client/replay_traffic.h"

namespace trajpred::client {
namespace {

namespace v1 = trajpred::v1;

constexpr char kTable[] =
    "\n"
    "RMSE (m) against the file's own future (predictions whose 5 s future is in the file):\n"
    "| predictions | n | 1 s | 2 s | 3 s | 4 s | 5 s |\n"
    "|---|---|---|---|---|---|---|\n";

class ReplayReportTest : public ::testing::Test {
 protected:
  ReplayReportTest() : file_(testing::StraightRoad(3, 4, 199)), rec_(file_.recordings.at(0)) {}

  // Frame 40: vehicles 2 and 6 by the model (the recorded future), 7 by the fallback (1 m off),
  // one incomplete; frame 41: an error; frame 45: vehicle 2 by the model, two frames skipped.
  std::vector<v1::FrameResult> Results() const {
    std::vector<v1::FrameResult> results(3);
    v1::FrameResult& a = results[0];
    a.set_frame_id(40);
    a.mutable_model()->set_name("m");
    a.mutable_model()->set_architecture("cnn_lstm");
    a.mutable_model()->set_version("0123456789abcdef");
    *a.add_predictions() = testing::RecordedFuture(rec_, 2, 40);
    *a.add_predictions() = testing::RecordedFuture(rec_, 6, 40);
    v1::VehiclePrediction* fallback = a.add_predictions();
    *fallback = testing::RecordedFuture(rec_, 7, 40, 1.0);
    fallback->set_fallback(true);
    a.add_incomplete()->set_vehicle_id(9);
    results[1].set_frame_id(41);
    results[1].mutable_error()->set_message("frame 41: vehicle 3: x is NaN");
    v1::FrameResult& c = results[2];
    c.set_frame_id(45);
    c.set_skipped_frames(2);
    *c.mutable_model() = a.model();
    *c.add_predictions() = testing::RecordedFuture(rec_, 2, 45);
    return results;
  }

  TrackFile file_;
  const Recording& rec_;
};

TEST_F(ReplayReportTest, PrintsTheRunTheTallyAndTheRmseTable) {
  ReplayTally tally(rec_);
  const std::vector<v1::FrameResult> results = Results();
  tally.Add(results[0], {300, 200, 50});
  tally.AddBreak(40, 1, "UNAVAILABLE: gone");
  tally.Add(results[1], {300, 200, 50});
  tally.Add(results[2], {300, 200, 50});
  ReplayRun run;
  run.input = "road.csv";
  run.frames = {40, 69};
  run.rate = "lockstep";
  run.fallback = true;
  run.elapsed_s = 2;
  run.latency_ms = {1.5, 2.25, 3, 4.126};
  run.out = "p.csv";
  run.out_rows = 4;
  EXPECT_EQ(
      ReplayReport(run, tally),
      std::string("replayed road.csv frames 40-69 (30 frames, 3 s of traffic) at rate lockstep\n"
                  "elapsed 2.00 s: 15.0 frames/s sent, 1.0 frames/s predicted (0.1x real time)\n"
                  "results 3, skipped by the server 2, frame errors 1\n"
                  "first frame error: frame 41: vehicle 3: x is NaN\n"
                  "reconnects 1, frames lost 1 (sent, never answered)\n"
                  "  stream ended after frame 40 (UNAVAILABLE: gone): 1 frames lost; tracks "
                  "restart on the next replica (3 s of history before predictions resume): "
                  "predictions resumed at frame 45, 5 frames later\n"
                  "model m cnn_lstm 0123456789ab: 2 frames\n"
                  "vehicles per predicted frame: model 1.5 (min 1, max 2), incomplete 0.5, "
                  "fallback total 1\n"
                  "answer bytes per result: 300 (predictions 200, incomplete 50)\n"
                  "per-frame latency (send -> result) ms: p50 1.50 p90 2.25 p99 3.00 max 4.13\n"
                  "wrote 4 predictions to p.csv\n"
                  "\n"
                  "coverage: model answers / vehicles of the answered frames, and / vehicles "
                  "with their own 3 s history (model + fallback answers):\n"
                  "| lane | vehicles | model | model / vehicles | own history | model / own "
                  "history |\n"
                  "|---|---|---|---|---|---|\n"
                  "| 1 | 8 | 2 | 25.0 % | 2 | 100.0 % |\n"
                  "| 2 | 8 | 1 | 12.5 % | 2 | 50.0 % |\n"
                  "| 3 | 8 | 0 | 0.0 % | 0 | - |\n"
                  "| all | 24 | 3 | 12.5 % | 4 | 75.0 % |\n") +
          kTable +
          "| model | 3 | 0.0000 | 0.0000 | 0.0000 | 0.0000 | 0.0000 |\n"
          "| fallback | 1 | 1.0000 | 1.0000 | 1.0000 | 1.0000 | 1.0000 |\n");
}

// Without a fallback model, the vehicles with their own history are not known.
TEST_F(ReplayReportTest, CoverageWithoutAFallbackIsAgainstEveryVehicleOnly) {
  ReplayTally tally(rec_);
  for (const v1::FrameResult& r : Results()) tally.Add(r, {});
  EXPECT_EQ(CoverageTable(tally, false),
            "\n"
            "coverage: model answers / vehicles of the answered frames (a --fallback_model also "
            "counts the vehicles with their own 3 s history):\n"
            "| lane | vehicles | model | model / vehicles |\n"
            "|---|---|---|---|\n"
            "| 1 | 8 | 2 | 25.0 % |\n"
            "| 2 | 8 | 1 | 12.5 % |\n"
            "| 3 | 8 | 0 | 0.0 % |\n"
            "| all | 24 | 3 | 12.5 % |\n");
}

// No result: zeros, no optional line (no coverage table), and a model row of nan with no fallback
// row.
TEST_F(ReplayReportTest, AReplayWithoutResultsPrintsZerosAndNoOptionalLine) {
  const ReplayTally tally(rec_);
  ReplayRun run;
  run.input = "road.csv";
  run.frames = {0, 199};
  run.rate = "max";
  run.elapsed_s = 0.5;
  EXPECT_EQ(
      ReplayReport(run, tally),
      std::string("replayed road.csv frames 0-199 (200 frames, 20 s of traffic) at rate max\n"
                  "elapsed 0.50 s: 400.0 frames/s sent, 0.0 frames/s predicted (0.0x real time)\n"
                  "results 0, skipped by the server 0, frame errors 0\n"
                  "vehicles per predicted frame: model 0.0 (min 0, max 0), incomplete 0.0, "
                  "fallback total 0\n"
                  "answer bytes per result: 0 (predictions 0, incomplete 0)\n"
                  "per-frame latency (send -> result) ms: p50 0.00 p90 0.00 p99 0.00 max 0.00\n") +
          kTable + "| model | 0 | nan | nan | nan | nan | nan |\n");
}

// The rows of a predictions file score as the replay that wrote them did.
TEST_F(ReplayReportTest, ScoreOfTheSavedPredictionsPrintsTheReplaysTable) {
  ReplayTally tally(rec_);
  std::vector<PredictionRow> rows;
  for (const v1::FrameResult& r : Results()) {
    tally.Add(r, {});
    if (r.has_error()) continue;
    for (const v1::VehiclePrediction& p : r.predictions()) {
      PredictionRow row;
      row.frame = r.frame_id();
      row.vehicle = p.vehicle_id();
      row.fallback = p.fallback();
      for (int k = 0; k < 10; ++k) {
        row.future[2 * k] = p.future().points(k).x();
        row.future[2 * k + 1] = p.future().points(k).y();
      }
      rows.push_back(row);
    }
  }
  const std::string table = RmseTable(tally.model_rmse(), tally.fallback_rmse());
  EXPECT_EQ(ScoreReport("p.csv", "road.csv", rows, rec_),
            "scored p.csv: 4 predictions (model 3, fallback 1) against road.csv\n" + table);
  EXPECT_THAT(table, ::testing::HasSubstr("| fallback | 1 |"));
}

}  // namespace
}  // namespace trajpred::client
