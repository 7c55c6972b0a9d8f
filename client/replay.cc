#include "client/replay.h"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "absl/flags/declare.h"
#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "client/connection.h"
#include "client/replay_input.h"
#include "client/replay_offline.h"
#include "client/replay_options.h"
#include "client/replay_predictions.h"
#include "client/replay_progress.h"
#include "client/replay_report.h"
#include "client/replay_sections.h"
#include "client/replay_stream.h"
#include "client/replay_tally.h"
#include "client/shared_flags.h"
#include "model/core/architecture.h"
#include "model/dataset/pieces.h"
#include "model/weights/model_file.h"

ABSL_DECLARE_FLAG(std::string, wire);
ABSL_FLAG(std::string, rate, "1x",
          "1x (real time), Nx (N times real time), max (as fast as possible; frames the server "
          "cannot keep up with are skipped) or lockstep (each frame after the previous result)");
ABSL_FLAG(std::string, frames, "",
          "A-B: replay NGSIM frames A to B inclusive (default: the whole period)");
ABSL_FLAG(std::string, location, "us-101",
          "combined CSVs: the location replayed or scored against");
ABSL_FLAG(std::string, sumo_fcd, "",
          "instead of --ngsim: a SUMO FCD file (sumo --fcd-output, .xml or .xml.gz) of a straight "
          "corridor along +x, read into NGSIM's tracks (docs/DATASET.md)");
ABSL_FLAG(double, sumo_median_y, 0,
          "with --sumo_fcd: the y (m) of the corridor's median-side lane border");
ABSL_FLAG(double, sumo_lane_width, 3.2,
          "with --sumo_fcd: the lane width (m) lanes are numbered by");
ABSL_FLAG(std::string, fallback_model, "",
          "answer the vehicles the model does not (e.g. constant_velocity)");
ABSL_FLAG(std::string, offline_model, "",
          "also run the offline pipeline (every-vehicle pieces of the same frames, all lanes) "
          "through this weights file and print its RMSE next to the stream's");
ABSL_FLAG(std::string, out, "",
          "write every prediction to this file, CSV (.csv) or JSON Lines (.jsonl): frame, time_us, "
          "vehicle, model, version, fallback, x1,y1 … x10,y10 (metres, point k at t + 0.5·k s), "
          "neighbour0 … neighbour8 (slot order, -1 empty), slot_mask (the slots the answer read)");
ABSL_FLAG(std::string, out_format, "", "csv or jsonl (default: from the extension of --out)");
ABSL_FLAG(std::string, progress, "auto",
          "on: a progress line on stderr (rewritten every second on a terminal, a new line every "
          "5 s otherwise); auto: on when stderr is a terminal; off");
ABSL_FLAG(int32_t, reconnects, 5,
          "times a stream that ends UNAVAILABLE (its replica stopped or the connection broke) is "
          "reopened, on any replica of --target, going on from the next frame (0 to 1000; 0: fail "
          "instead)");
ABSL_FLAG(int32_t, sections, 1,
          "cut the corridor (the replayed frames' extent along the road) into N sections, each "
          "streamed on its own SceneStream with --halo_m metres of traffic beyond either end; each "
          "vehicle's answer is the owning section's (1 to 64; 1: one stream)");
ABSL_FLAG(double, halo_m, trajpred::client::kDefaultHaloMetres,
          "with --sections: metres of traffic each section's stream carries beyond its own range "
          "(200: the eight neighbours' reach in dense traffic plus 3.5 s at 130 km/h); the report "
          "counts the answers whose neighbours or histories fell outside");
ABSL_FLAG(int64_t, shuffle_seed, -1,
          "with a list of replicas in --target (ipv4:A:P,B:Q or HOST:PORT,HOST:PORT): the seed of "
          "the order they are taken in, section k starting on the k-th (-1: a random seed, "
          "printed in the report), so that separate clients' streams spread over them");
ABSL_FLAG(std::string, predictions, "", "the CSV or JSON Lines file `replay --out` wrote");

namespace trajpred::client {
namespace {

constexpr char kWho[] = "trajpred-client replay";
constexpr char kScoreWho[] = "trajpred-client score";

int Fail(const char* who, absl::string_view what) {
  std::fprintf(stderr, "%s: %.*s\n", who, static_cast<int>(what.size()), what.data());
  return 1;
}

ReplayInput InputFromFlags() {
  ReplayInput input;
  input.ngsim = absl::GetFlag(FLAGS_ngsim);
  input.sumo_fcd = absl::GetFlag(FLAGS_sumo_fcd);
  input.sumo_median_y = absl::GetFlag(FLAGS_sumo_median_y);
  input.sumo_lane_width = absl::GetFlag(FLAGS_sumo_lane_width);
  input.location = absl::GetFlag(FLAGS_location);
  input.period = absl::GetFlag(FLAGS_period).value_or(0);
  return input;
}

// The flags as ReplayOptions, or the usage error.
absl::StatusOr<ReplayOptions> ReplayOptionsFromFlags() {
  ReplayOptions o;
  o.input = InputFromFlags();
  absl::StatusOr<ReplayRate> rate = ReplayRate::Parse(absl::GetFlag(FLAGS_rate));
  if (!rate.ok()) return rate.status();
  o.rate = *std::move(rate);
  absl::StatusOr<std::optional<FrameRange>> frames = ParseFrameRange(absl::GetFlag(FLAGS_frames));
  if (!frames.ok()) return frames.status();
  o.frames = *frames;
  absl::StatusOr<ProgressStyle> progress =
      ParseProgress(absl::GetFlag(FLAGS_progress), isatty(STDERR_FILENO) == 1);
  if (!progress.ok()) return progress.status();
  o.progress = *progress;
  const std::string wire = absl::GetFlag(FLAGS_wire);
  if (wire != "typed" && wire != "packed") {
    return absl::InvalidArgumentError(
        absl::StrCat("--wire must be typed or packed, got '", wire, "'"));
  }
  o.packed = wire == "packed";
  o.out = absl::GetFlag(FLAGS_out);
  const std::string out_format = absl::GetFlag(FLAGS_out_format);
  if (o.out.empty() && !out_format.empty()) {
    return absl::InvalidArgumentError("--out_format goes with --out FILE");
  }
  if (!o.out.empty()) {
    absl::StatusOr<PredictionsFormat> format = ChoosePredictionsFormat(o.out, out_format);
    if (!format.ok()) return format.status();
    o.out_format = *format;
  }
  o.reconnects = absl::GetFlag(FLAGS_reconnects);
  o.sections = absl::GetFlag(FLAGS_sections);
  o.halo_m = absl::GetFlag(FLAGS_halo_m);
  o.shuffle_seed = absl::GetFlag(FLAGS_shuffle_seed);
  o.model = absl::GetFlag(FLAGS_model);
  o.fallback_model = absl::GetFlag(FLAGS_fallback_model);
  o.offline_model = absl::GetFlag(FLAGS_offline_model);
  if (absl::Status s = o.Validate(); !s.ok()) return s;
  return o;
}

// The file `input` names, noting on stderr the tracks dropped while reading it.
absl::StatusOr<TrackFile> ReadInput(const ReplayInput& input) {
  absl::StatusOr<TrackFile> file = ReadReplayInput(input);
  if (file.ok() && file->report.tracks_dropped > 0) {
    std::fprintf(stderr, "note: %lld tracks with problems were dropped while reading\n",
                 static_cast<long long>(file->report.tracks_dropped));
  }
  return file;
}

// The offline pipeline's row of the RMSE table, through the weights file at `path`.
absl::Status PrintOfflineRow(const std::string& path, const Recording& rec,
                             const FrameIndex& frames, FrameRange range) {
  absl::StatusOr<LoadedModel> offline = LoadModelFile(path);
  if (!offline.ok()) {
    return absl::Status(offline.status().code(),
                        absl::StrCat("--offline_model: ", offline.status().message()));
  }
  const absl::StatusOr<HorizonRmse> rmse = OfflineRmse(rec, frames, range, *offline->predictor);
  if (!rmse.ok()) return rmse.status();
  std::printf("%s\n",
              rmse->Row(absl::StrCat("offline pieces, ", ArchitectureName(offline->architecture),
                                     " ", offline->version.substr(0, 12)))
                  .c_str());
  return absl::OkStatus();
}

// Each section's target: with a list of replicas, one channel to each, in the order the seed
// shuffles them, rotated by the section; otherwise the connection's one channel for all.
std::vector<StreamTarget> SectionTargets(const Connection& connection, int sections, uint64_t seed,
                                         std::string* order) {
  const auto prepare = [&connection](grpc::ClientContext* ctx) { connection.Prepare(ctx); };
  const std::vector<std::string> listed = ListedTargets(connection.target());
  if (listed.size() <= 1) {
    return std::vector<StreamTarget>(
        sections, StreamTarget{{connection.NewChannel()}, {}, prepare, connection.target()});
  }
  const std::vector<std::string> shuffled = ShuffledTargets(listed, seed);
  *order = absl::StrCat("replicas in the order of --shuffle_seed=", seed, ": ",
                        absl::StrJoin(shuffled, ", "), "\n");
  std::vector<std::shared_ptr<grpc::Channel>> channels;
  for (const std::string& t : shuffled) channels.push_back(connection.NewChannelTo(t));
  std::vector<StreamTarget> targets;
  for (int k = 0; k < sections; ++k) {
    StreamTarget t{{}, {}, prepare, connection.target()};
    for (size_t i = 0; i < shuffled.size(); ++i) {
      const size_t c = (k + i) % shuffled.size();
      t.channels.push_back(channels[c]);
      t.names.push_back(shuffled[c]);
    }
    targets.push_back(std::move(t));
  }
  return targets;
}

int Replay(const std::vector<std::string>&) {
  const absl::StatusOr<ReplayOptions> options = ReplayOptionsFromFlags();
  if (!options.ok()) return UsageError(kWho, options.status().message());
  absl::StatusOr<Connection> connection = Connection::FromFlags(/*address_list=*/true);
  if (!connection.ok()) return UsageError(kWho, connection.status().message());

  // Before the file is read, so that a bad path fails at once.
  std::unique_ptr<PredictionsWriter> out;
  if (!options->out.empty()) {
    absl::StatusOr<std::unique_ptr<PredictionsWriter>> opened =
        PredictionsWriter::Open(options->out, options->out_format);
    if (!opened.ok()) return Fail(kWho, opened.status().message());
    out = *std::move(opened);
  }
  absl::StatusOr<TrackFile> file = ReadInput(options->input);
  if (!file.ok()) return Fail(kWho, file.status().message());
  const Recording& rec = file->recordings[options->input.period];
  const absl::StatusOr<FrameRange> range = ReplayedFrames(rec, options->frames);
  if (!range.ok()) return Fail(kWho, range.status().message());
  const FrameIndex frames(rec);

  std::optional<SectionPlan> plan;
  if (options->sections > 1) {
    absl::StatusOr<SectionPlan> p =
        SectionPlan::ForFrames(frames, *range, options->sections, options->halo_m);
    if (!p.ok()) return Fail(kWho, p.status().message());
    plan = *p;
  }
  const uint64_t seed = options->shuffle_seed >= 0 ? static_cast<uint64_t>(options->shuffle_seed)
                                                   : std::random_device()() >> 1;
  std::string replica_order;
  const std::vector<StreamTarget> targets =
      SectionTargets(*connection, options->sections, seed, &replica_order);
  StreamReplayOptions stream_options;
  stream_options.frames = *range;
  stream_options.rate = options->rate;
  stream_options.packed = options->packed;
  stream_options.model = options->model;
  stream_options.fallback_model = options->fallback_model;
  stream_options.reconnects = options->reconnects;
  if (options->progress == ProgressStyle::kNone && absl::GetFlag(FLAGS_progress) == "auto") {
    std::fputs(ScheduleNotice(range->size(), options->rate.speedup(), options->rate.text()).c_str(),
               stderr);
  }
  ReplayProgress progress(stderr, options->progress, range->first, range->size(),
                          options->rate.speedup());
  ReplayTally tally(rec);
  const auto start = std::chrono::steady_clock::now();
  absl::StatusOr<StreamEnd> end;
  std::optional<SectionsEnd> sections;
  if (plan) {
    absl::StatusOr<SectionsEnd> s =
        ReplaySections(targets, frames, *plan, stream_options, &progress, &tally, out.get());
    if (s.ok()) {
      end = s->end;
      sections = *std::move(s);
    } else {
      end = s.status();
    }
  } else {
    end = ReplayStream(targets[0], frames, stream_options, &progress, &tally, out.get());
  }
  if (!end.ok()) {
    // The first stream refused outright: the status is the call's.
    const std::string hint = connection->Hint(grpc::Status(
        static_cast<grpc::StatusCode>(end.status().code()), std::string(end.status().message())));
    return Fail(kWho, hint.empty() ? std::string(end.status().message())
                                   : absl::StrCat(end.status().message(), " (", hint, ")"));
  }
  progress.Finish();
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  absl::Status results_status = end->results_status;
  if (out != nullptr && results_status.ok()) results_status = out->Close();
  if (!results_status.ok()) return Fail(kWho, results_status.message());

  ReplayRun run;
  run.input = options->input.track_input().path;
  run.frames = *range;
  run.rate = options->rate.text();
  run.fallback = !options->fallback_model.empty();
  run.elapsed_s = elapsed;
  run.latency_ms = {progress.LatencyMs(0.5), progress.LatencyMs(0.9), progress.LatencyMs(0.99),
                    progress.LatencyMs(1.0)};
  if (out != nullptr) {
    run.out = options->out;
    run.out_rows = out->rows();
  }
  std::fputs(ReplayReport(run, tally).c_str(), stdout);
  std::fputs(replica_order.c_str(), stdout);
  if (sections) std::fputs(SectionsReport(*plan, *sections).c_str(), stdout);
  if (!options->offline_model.empty()) {
    if (absl::Status s = PrintOfflineRow(options->offline_model, rec, frames, *range); !s.ok()) {
      return Fail(kWho, s.message());
    }
  }
  const grpc::Status& status = end->status;
  if (status.error_code() == grpc::StatusCode::UNAVAILABLE && end->newest_answered < range->last) {
    // Every replica is draining or gone: what was answered is above, the rest is to be sent to
    // a serving one (a new stream starts its tracks afresh).
    return Fail(kWho, absl::StrCat("the server ended the stream after frame ", end->newest_answered,
                                   " (", connection->Describe(status),
                                   "); reconnect and replay the rest with --frames ",
                                   end->newest_answered + 1, "-", range->last));
  }
  if (!status.ok()) return Fail(kWho, connection->Describe(status));
  return 0;
}

int Score(const std::vector<std::string>&) {
  ScoreOptions options;
  options.predictions = absl::GetFlag(FLAGS_predictions);
  options.input = InputFromFlags();
  if (absl::Status s = options.Validate(); !s.ok()) return UsageError(kScoreWho, s.message());

  absl::StatusOr<std::vector<PredictionRow>> rows = ReadPredictions(options.predictions);
  if (!rows.ok()) {
    return Fail(kScoreWho, absl::StrCat("--predictions: ", rows.status().message()));
  }
  absl::StatusOr<TrackFile> file = ReadInput(options.input);
  if (!file.ok()) return Fail(kScoreWho, file.status().message());
  std::fputs(ScoreReport(options.predictions, options.input.track_input().path, *rows,
                         file->recordings[options.input.period])
                 .c_str(),
             stdout);
  return 0;
}

}  // namespace

Command ReplayCommand() {
  std::vector<std::string> flags = {
      "ngsim",         "sumo_fcd", "sumo_median_y", "sumo_lane_width", "rate",
      "frames",        "period",   "location",      "model",           "fallback_model",
      "offline_model", "out",      "out_format",    "progress",        "reconnects",
      "wire",          "sections", "halo_m",        "shuffle_seed"};
  for (std::string& name : ConnectionFlagNames()) {
    if (name != "timeout") flags.push_back(std::move(name));
  }
  return {"replay",
          "stream an NGSIM or SUMO FCD file to SceneStream and report RMSE, vehicles per frame, "
          "coverage by lane and latency",
          "usage: trajpred-client replay --ngsim FILE|--sumo_fcd FILE [--rate 1x|Nx|max|lockstep] "
          "[--frames A-B] "
          "[--out FILE.csv|FILE.jsonl] [--wire typed|packed] [flags]\n"
          "Streams every vehicle of every frame to SceneStream and reports RMSE at 1-5 s against\n"
          "the file's own future, vehicles predicted per frame, the model's coverage by lane\n"
          "(its answers / the frames' vehicles; with --fallback_model also / the vehicles with\n"
          "their own 3 s history) and per-frame latency. The stream has no deadline: it lasts\n"
          "as long as the file. --out saves every prediction, one row per vehicle and frame\n"
          "(columns: see --out; JSON Lines has \"future\": [[x, y] x 10]\n"
          "and \"neighbours\": [9 ids] instead of the numbered columns); `trajpred-client score`\n"
          "computes the same RMSE from that file. A stream that ends UNAVAILABLE (its replica\n"
          "stopped) is reopened on a replica of --target and goes on from the next frame; the\n"
          "report counts the frames lost and when predictions resumed (--reconnects).\n"
          "--sections=N cuts the corridor into N sections along the road, each its own stream\n"
          "with --halo_m metres of traffic beyond its ends; each vehicle's answer is its own\n"
          "section's, and the report counts those whose neighbours or histories fell outside\n"
          "the halo. --target may list replicas (ipv4:A:P,B:Q or HOST:PORT,HOST:PORT): they are\n"
          "taken in a shuffled order (--shuffle_seed), section k starting on the k-th.",
          std::move(flags), Replay};
}

Command ScoreCommand() {
  return {"score",
          "RMSE at 1-5 s of a replay's saved predictions against an NGSIM or SUMO FCD file's "
          "recorded future",
          "usage: trajpred-client score --predictions FILE --ngsim FILE|--sumo_fcd FILE "
          "[--period N] "
          "[--location L]\n"
          "Reads the CSV or JSON Lines file `trajpred-client replay --out` wrote and prints the\n"
          "RMSE table replay prints, model and fallback predictions apart. Calls no server.",
          {"predictions", "ngsim", "sumo_fcd", "sumo_median_y", "sumo_lane_width", "period",
           "location"},
          Score};
}

}  // namespace trajpred::client
