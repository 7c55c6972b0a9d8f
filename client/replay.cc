#include "client/replay.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "absl/flags/declare.h"
#include "absl/flags/flag.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "client/connection.h"
#include "client/replay_frames.h"
#include "client/replay_predictions.h"
#include "client/replay_progress.h"
#include "client/replay_rmse.h"
#include "client/shared_flags.h"
#include "google/protobuf/io/coded_stream.h"
#include "model/ngsim/ngsim_reader.h"
#include "model/ngsim/pieces.h"
#include "model/ngsim/track_file.h"
#include "model/weights/model_file.h"
#include "model/weights/safetensors.h"
#include "proto/codec/scene_codec.h"
#include "trajpred/v1/stream.grpc.pb.h"
#include "util/file_io.h"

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
          "answer incomplete neighbourhoods with this model (e.g. constant_velocity)");
ABSL_FLAG(std::string, offline_model, "",
          "also run the offline pipeline (every-vehicle pieces of the same frames, all lanes) "
          "through this weights file and print its RMSE next to the stream's");
ABSL_FLAG(std::string, out, "",
          "write every prediction to this file, CSV (.csv) or JSON Lines (.jsonl): frame, time_us, "
          "vehicle, model, version, fallback, x1,y1 … x10,y10 (metres, point k at t + 0.5·k s), "
          "neighbour0 … neighbour8 (slot order, -1 empty)");
ABSL_FLAG(std::string, out_format, "", "csv or jsonl (default: from the extension of --out)");
ABSL_FLAG(std::string, progress, "auto",
          "on: a progress line on stderr (rewritten every second on a terminal, a new line every "
          "5 s otherwise); auto: on when stderr is a terminal; off");
ABSL_FLAG(int32_t, reconnects, 5,
          "times a stream that ends UNAVAILABLE (its replica stopped or the connection broke) is "
          "reopened, on any replica of --target, going on from the next frame (0 to 1000; 0: fail "
          "instead)");
ABSL_FLAG(std::string, predictions, "", "the CSV or JSON Lines file `replay --out` wrote");

namespace trajpred::client {
namespace {

namespace v1 = trajpred::v1;
using Clock = std::chrono::steady_clock;

constexpr char kWho[] = "trajpred-client replay";
constexpr char kScoreWho[] = "trajpred-client score";

int Fail(const char* who, const std::string& what) {
  std::fprintf(stderr, "%s: %s\n", who, what.c_str());
  return 1;
}

// A stream's replica went away under it: after which answered frame, how many sent frames were
// never answered, why, and the first frame the next stream predicted with the model (-1: none).
// The next replica starts with no tracks, so predictions resume only once vehicles have 3 s of
// history again.
struct StreamBreak {
  int64_t after_frame;
  int64_t lost;
  std::string why;
  int64_t resumed_at;
};

// The bytes of one FrameResult as the server sent it (before unpacking), and the parts that carry
// the predictions and the incomplete list in either wire form, each with its field's tag and
// length, so that typed and packed answers can be compared.
struct AnswerBytes {
  int64_t total = 0;
  int64_t predictions = 0;
  int64_t incomplete = 0;
};

AnswerBytes BytesOf(const v1::FrameResult& r) {
  auto field = [](size_t size) {  // every field here has a one-byte tag (numbers below 16)
    return static_cast<int64_t>(1 + google::protobuf::io::CodedOutputStream::VarintSize64(size) +
                                size);
  };
  AnswerBytes b;
  b.total = static_cast<int64_t>(r.ByteSizeLong());  // also caches every part's size, read below
  for (const v1::VehiclePrediction& p : r.predictions()) b.predictions += field(p.GetCachedSize());
  for (const v1::IncompleteVehicle& v : r.incomplete()) b.incomplete += field(v.GetCachedSize());
  if (r.has_packed_predictions()) b.predictions += field(r.packed_predictions().GetCachedSize());
  if (r.has_packed_incomplete()) b.incomplete += field(r.packed_incomplete().GetCachedSize());
  return b;
}

// How long a reconnect waits for a replica of the target to be ready.
constexpr auto kReconnectWait = std::chrono::seconds(10);

// How fast to send: lockstep, or `speedup` times real time (0: as fast as possible).
struct Pace {
  bool lockstep = false;
  double speedup = 0;
};

// N is bounded so that the send schedule (frame × 100 ms / N) stays a representable time.
absl::StatusOr<Pace> ParseRate(const std::string& rate) {
  Pace pace;
  if (rate == "lockstep") {
    pace.lockstep = true;
  } else if (rate != "max") {
    if (rate.empty() || rate.back() != 'x' ||
        !absl::SimpleAtod(rate.substr(0, rate.size() - 1), &pace.speedup) ||
        !(pace.speedup >= 0.001 && pace.speedup <= 1e6)) {
      return absl::InvalidArgumentError(absl::StrCat(
          "--rate '", rate, "' is not 1x, Nx (N from 0.001 to 1000000), max or lockstep"));
    }
  }
  return pace;
}

// --frames A-B, or nullopt for the whole period.
absl::StatusOr<std::optional<std::pair<int32_t, int32_t>>> ParseFrames(const std::string& text) {
  if (text.empty()) return std::nullopt;
  std::vector<std::string> ab = absl::StrSplit(text, '-');
  int32_t a = 0;
  int32_t b = 0;
  if (ab.size() != 2 || !absl::SimpleAtoi(ab[0], &a) || !absl::SimpleAtoi(ab[1], &b) || a > b) {
    return absl::InvalidArgumentError(absl::StrCat("--frames '", text, "' is not A-B with A <= B"));
  }
  return std::make_pair(a, b);
}

// --progress against whether stderr is a terminal.
absl::StatusOr<ProgressStyle> ParseProgress(const std::string& progress) {
  const bool terminal = isatty(STDERR_FILENO) == 1;
  if (progress == "off") return ProgressStyle::kNone;
  if (progress == "on") return terminal ? ProgressStyle::kInPlace : ProgressStyle::kLines;
  // A pipe or a log gets the report at the end only unless asked: periodic lines would be
  // interleaved with whatever else the caller captures there.
  if (progress == "auto") return terminal ? ProgressStyle::kInPlace : ProgressStyle::kNone;
  return absl::InvalidArgumentError(
      absl::StrCat("--progress '", progress, "' is not auto, on or off"));
}

// --period, checked before the file is read.
absl::StatusOr<int32_t> ParsePeriod() {
  const int32_t period = absl::GetFlag(FLAGS_period).value_or(0);
  if (period < 0) {
    return absl::InvalidArgumentError(absl::StrCat("--period must be >= 0, got ", period));
  }
  return period;
}

// --ngsim or --sumo_fcd (exactly one of them), checked before the file is read.
absl::StatusOr<TrackInput> TrackInputFromFlags() {
  const std::string ngsim = absl::GetFlag(FLAGS_ngsim);
  const std::string sumo = absl::GetFlag(FLAGS_sumo_fcd);
  if (ngsim.empty() == sumo.empty()) {
    return absl::InvalidArgumentError(ngsim.empty() ? "--ngsim FILE or --sumo_fcd FILE is required"
                                                    : "--ngsim and --sumo_fcd exclude each other");
  }
  const double lane_width = absl::GetFlag(FLAGS_sumo_lane_width);
  if (!(lane_width >= 1 && lane_width <= 10)) {
    return absl::InvalidArgumentError(
        absl::StrCat("--sumo_lane_width must be between 1 and 10 m, got ", lane_width));
  }
  if (!std::isfinite(absl::GetFlag(FLAGS_sumo_median_y))) {
    return absl::InvalidArgumentError("--sumo_median_y must be finite");
  }
  if (ngsim.empty()) return TrackInput{sumo, TrackFormat::kSumoFcd};
  return TrackInput{ngsim, TrackFormat::kNgsim};
}

// The input file, of which recording --period is replayed or scored against.
absl::StatusOr<NgsimFile> ReadRecordings(const TrackInput& input, int32_t period) {
  TrackReadOptions read_options;
  read_options.ngsim.location = absl::GetFlag(FLAGS_location);
  read_options.sumo.median_y_m = absl::GetFlag(FLAGS_sumo_median_y);
  read_options.sumo.lane_width_m = absl::GetFlag(FLAGS_sumo_lane_width);
  absl::StatusOr<TrackFile> track_file = ReadTrackFile(input, read_options);
  if (!track_file.ok()) {
    const absl::Status& s = track_file.status();
    const char* flag = input.format == TrackFormat::kNgsim ? "--ngsim" : "--sumo_fcd";
    if (absl::IsInvalidArgument(s) || absl::IsResourceExhausted(s)) return s;
    return absl::NotFoundError(absl::StrCat(flag, ": ", s.message()));
  }
  NgsimFile* file = &track_file->file;
  if (file->recordings.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(input.path, ": no track was accepted"));
  }
  if (period >= static_cast<int64_t>(file->recordings.size())) {
    return absl::InvalidArgumentError(absl::StrCat(
        "--period ", period, ": the file holds ", file->recordings.size(), " recording period(s)"));
  }
  if (file->recordings[period].tracks.empty()) {
    return absl::InvalidArgumentError("the recording period holds no tracks");
  }
  if (file->report.tracks_dropped > 0) {
    std::fprintf(stderr, "note: %lld tracks with problems were dropped while reading\n",
                 static_cast<long long>(file->report.tracks_dropped));
  }
  return std::move(*file);
}

// The 20 values HorizonRmse takes, from a streamed prediction (empty unless it has 10 points).
std::vector<double> FuturePoints(const v1::VehiclePrediction& p) {
  std::vector<double> xy;
  if (p.future().points_size() != 10) return xy;
  xy.reserve(20);
  for (const v1::Point& point : p.future().points()) {
    xy.push_back(point.x());
    xy.push_back(point.y());
  }
  return xy;
}

int Replay(const std::vector<std::string>&) {
  const absl::StatusOr<TrackInput> input = TrackInputFromFlags();
  if (!input.ok()) return UsageError(kWho, input.status().message());
  const std::string& ngsim = input->path;
  const std::string rate = absl::GetFlag(FLAGS_rate);
  const absl::StatusOr<Pace> pace = ParseRate(rate);
  if (!pace.ok()) return UsageError(kWho, pace.status().message());
  const absl::StatusOr<std::optional<std::pair<int32_t, int32_t>>> range =
      ParseFrames(absl::GetFlag(FLAGS_frames));
  if (!range.ok()) return UsageError(kWho, range.status().message());
  const absl::StatusOr<int32_t> period = ParsePeriod();
  if (!period.ok()) return UsageError(kWho, period.status().message());
  const absl::StatusOr<ProgressStyle> progress_style = ParseProgress(absl::GetFlag(FLAGS_progress));
  if (!progress_style.ok()) return UsageError(kWho, progress_style.status().message());
  const std::string wire = absl::GetFlag(FLAGS_wire);
  if (wire != "typed" && wire != "packed") {
    return UsageError(kWho, absl::StrCat("--wire must be typed or packed, got '", wire, "'"));
  }
  const bool packed = wire == "packed";
  const std::string out_path = absl::GetFlag(FLAGS_out);
  std::optional<PredictionsFormat> out_format;
  if (!out_path.empty() || !absl::GetFlag(FLAGS_out_format).empty()) {
    if (out_path.empty()) return UsageError(kWho, "--out_format goes with --out FILE");
    absl::StatusOr<PredictionsFormat> format =
        ChoosePredictionsFormat(out_path, absl::GetFlag(FLAGS_out_format));
    if (!format.ok()) return UsageError(kWho, format.status().message());
    out_format = *format;
  }
  const int32_t max_reconnects = absl::GetFlag(FLAGS_reconnects);
  if (max_reconnects < 0 || max_reconnects > 1000) {
    return UsageError(
        kWho, absl::StrCat("--reconnects must be between 0 and 1000, got ", max_reconnects));
  }
  absl::StatusOr<Connection> connection = Connection::FromFlags();
  if (!connection.ok()) return UsageError(kWho, connection.status().message());
  const std::string offline_model = absl::GetFlag(FLAGS_offline_model);

  // Before the file is read, so that a bad path fails at once.
  std::unique_ptr<PredictionsWriter> out;
  if (out_format) {
    absl::StatusOr<std::unique_ptr<PredictionsWriter>> opened =
        PredictionsWriter::Open(out_path, *out_format);
    if (!opened.ok()) return Fail(kWho, std::string(opened.status().message()));
    out = *std::move(opened);
  }
  absl::StatusOr<NgsimFile> file = ReadRecordings(*input, *period);
  if (!file.ok()) return Fail(kWho, std::string(file.status().message()));
  const NgsimRecording& rec = file->recordings[*period];
  const FrameIndex frames(rec);
  int32_t first = INT32_MAX;
  int32_t last = INT32_MIN;
  for (const NgsimTrack& t : rec.tracks) {
    first = std::min(first, t.first_frame);
    last = std::max(last, t.last_frame());
  }
  if (*range) {
    if ((*range)->first > last || (*range)->second < first) {
      return Fail(
          kWho, absl::StrCat("--frames ", absl::GetFlag(FLAGS_frames),
                             " selects no frame of the recording (frames ", first, "-", last, ")"));
    }
    first = std::max(first, (*range)->first);
    last = std::min(last, (*range)->second);
  }

  std::shared_ptr<grpc::Channel> channel = connection->NewChannel();
  auto stub = v1::SceneStream::NewStub(channel);
  const int64_t total = last - first + 1;
  std::mutex step_mu;
  std::condition_variable step_cv;
  int64_t answered_upto = first - 1;  // lockstep: the newest frame with a result on this stream
  bool reader_done = false;
  ReplayProgress progress(stderr, *progress_style, first, total, pace->speedup);
  const Clock::time_point start = Clock::now();

  std::vector<double> predicted_per_frame;
  std::vector<double> incomplete_per_frame;
  AnswerBytes answer_bytes;  // summed over every result
  int64_t fallback = 0;
  int64_t results = 0;
  int64_t skipped = 0;
  int64_t errors = 0;
  std::map<std::string, int64_t> versions;
  HorizonRmse model_rmse;
  HorizonRmse fallback_rmse;
  std::string first_error;
  absl::Status out_status;
  std::vector<StreamBreak> breaks;
  grpc::Status status;
  int64_t last_answered = first - 1;  // over every stream
  // One stream per pass; a stream that ends UNAVAILABLE is reopened (on whichever replica the
  // channel picks) and goes on from the first frame it did not send.
  for (int32_t next = first;;) {
    grpc::ClientContext ctx;
    connection->Prepare(&ctx);
    ctx.set_deadline(std::chrono::system_clock::time_point::max());  // as long as the file lasts
    auto stream = stub->StreamScene(&ctx);
    v1::StreamRequest config;
    config.mutable_config()->set_model(absl::GetFlag(FLAGS_model));
    config.mutable_config()->set_fallback_model(absl::GetFlag(FLAGS_fallback_model));
    config.mutable_config()->set_packed_results(packed);
    config.mutable_config()->set_packed_incomplete(packed);
    const int32_t stream_first = next;
    std::atomic<int64_t> sent_upto{next - 1};
    int64_t answered = next - 1;  // the newest frame with a result on this stream
    bool got_result = false;
    {
      std::lock_guard<std::mutex> lock(step_mu);
      answered_upto = next - 1;
      reader_done = false;
    }
    const bool configured = stream->Write(config);
    // The first stream refused outright: a wrong target or no server, nothing to report yet.
    if (!configured && breaks.empty()) return Fail(kWho, Describe(stream->Finish()));
    if (configured) {
      std::thread writer([&] {
        for (int32_t f = stream_first; f <= last; ++f) {
          if (pace->lockstep) {
            std::unique_lock<std::mutex> lock(step_mu);
            step_cv.wait(lock, [&] { return answered_upto >= f - 1 || reader_done; });
            if (reader_done) break;
          } else if (pace->speedup > 0) {
            std::this_thread::sleep_until(
                start + std::chrono::microseconds(
                            static_cast<int64_t>((f - first) * kNgsimFrameUs / pace->speedup)));
          }
          v1::StreamRequest r;
          *r.mutable_frame() = NgsimSceneFrame(frames, f, packed);
          progress.Sent(f);
          if (!stream->Write(r)) break;
          sent_upto = f;
        }
        stream->WritesDone();
      });
      v1::FrameResult r;
      while (stream->Read(&r)) {
        const AnswerBytes bytes = BytesOf(r);
        answer_bytes.total += bytes.total;
        answer_bytes.predictions += bytes.predictions;
        answer_bytes.incomplete += bytes.incomplete;
        // The packed form as messages: everything below reads `predictions` and `incomplete`. A
        // malformed answer ends the replay as a failed --out does.
        if (absl::Status s = api::UnpackFrameResult(&r); !s.ok()) {
          out_status = absl::DataLossError(absl::StrCat("frame ", r.frame_id(), ": ", s.message()));
          ctx.TryCancel();
          break;
        }
        progress.Read(r);
        got_result = true;
        answered = std::max(answered, r.frame_id());
        last_answered = std::max(last_answered, answered);
        ++results;
        skipped += r.skipped_frames();
        if (r.has_error()) {
          ++errors;
          if (first_error.empty()) first_error = r.error().message();
        } else {
          int64_t predicted = 0;
          for (const v1::VehiclePrediction& p : r.predictions()) {
            if (p.fallback()) {
              ++fallback;
              fallback_rmse.Add(rec, p.vehicle_id(), r.frame_id(), FuturePoints(p));
            } else {
              ++predicted;
              model_rmse.Add(rec, p.vehicle_id(), r.frame_id(), FuturePoints(p));
            }
          }
          if (predicted > 0 && !breaks.empty() && breaks.back().resumed_at < 0) {
            breaks.back().resumed_at = r.frame_id();
          }
          ++versions[absl::StrCat(r.model().name(), " ", r.model().architecture(), " ",
                                  r.model().version().substr(0, 12))];
          predicted_per_frame.push_back(static_cast<double>(predicted));
          incomplete_per_frame.push_back(static_cast<double>(r.incomplete_size()));
        }
        if (out != nullptr && out_status.ok()) {
          out_status = out->Add(r);
          // Predictions that cannot be saved are not worth computing.
          if (!out_status.ok()) ctx.TryCancel();
        }
        if (pace->lockstep) {
          std::lock_guard<std::mutex> lock(step_mu);
          answered_upto = std::max<int64_t>(answered_upto, r.frame_id());
          step_cv.notify_all();
        }
      }
      {
        std::lock_guard<std::mutex> lock(step_mu);
        reader_done = true;
        step_cv.notify_all();
      }
      writer.join();
    }
    status = stream->Finish();
    // The first stream failing before any result is a wrong target or a server down: reported
    // as such, not retried.
    const bool reconnect = status.error_code() == grpc::StatusCode::UNAVAILABLE &&
                           out_status.ok() && (got_result || !breaks.empty()) &&
                           static_cast<int32_t>(breaks.size()) < max_reconnects;
    if (!reconnect) break;
    breaks.push_back(StreamBreak{answered, sent_upto - answered, Describe(status), -1});
    next = static_cast<int32_t>(sent_upto + 1);
    if (next > last) {
      status = grpc::Status::OK;  // every frame was sent: nothing to go on with
      break;
    }
    if (!channel->WaitForConnected(std::chrono::system_clock::now() + kReconnectWait)) {
      status =
          grpc::Status(grpc::StatusCode::UNAVAILABLE,
                       absl::StrCat("the stream broke (", breaks.back().why, ") and no replica of ",
                                    connection->target(), " was ready within 10 s"));
      break;
    }
  }
  progress.Finish();
  const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
  if (out != nullptr && out_status.ok()) out_status = out->Close();
  if (!out_status.ok()) return Fail(kWho, std::string(out_status.message()));

  auto mean = [](const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x;
    return v.empty() ? 0.0 : s / v.size();
  };
  std::printf("replayed %s frames %d-%d (%lld frames, %.0f s of traffic) at rate %s\n",
              ngsim.c_str(), first, last, static_cast<long long>(total),
              total * kNgsimFrameUs / 1e6, rate.c_str());
  std::printf("elapsed %.2f s: %.1f frames/s sent, %.1f frames/s predicted (%.1fx real time)\n",
              elapsed, total / elapsed, (results - errors) / elapsed,
              (results - errors) / elapsed * kNgsimFrameUs / 1e6);
  std::printf("results %lld, skipped by the server %lld, frame errors %lld\n",
              static_cast<long long>(results), static_cast<long long>(skipped),
              static_cast<long long>(errors));
  if (!first_error.empty()) std::printf("first frame error: %s\n", first_error.c_str());
  if (!breaks.empty()) {
    int64_t lost = 0;
    for (const StreamBreak& b : breaks) lost += b.lost;
    std::printf("reconnects %zu, frames lost %lld (sent, never answered)\n", breaks.size(),
                static_cast<long long>(lost));
    for (const StreamBreak& b : breaks) {
      std::printf(
          "  stream ended after frame %lld (%s): %lld frames lost; tracks restart on the next "
          "replica (3 s of history before predictions resume): ",
          static_cast<long long>(b.after_frame), b.why.c_str(), static_cast<long long>(b.lost));
      if (b.resumed_at < 0) {
        std::printf("no prediction since\n");
      } else {
        std::printf("predictions resumed at frame %lld, %lld frames later\n",
                    static_cast<long long>(b.resumed_at),
                    static_cast<long long>(b.resumed_at - b.after_frame));
      }
    }
  }
  for (const auto& [v, n] : versions)
    std::printf("model %s: %lld frames\n", v.c_str(), static_cast<long long>(n));
  std::printf(
      "vehicles per predicted frame: model %.1f (min %.0f, max %.0f), incomplete %.1f, "
      "fallback total %lld\n",
      mean(predicted_per_frame),
      predicted_per_frame.empty()
          ? 0
          : *std::min_element(predicted_per_frame.begin(), predicted_per_frame.end()),
      predicted_per_frame.empty()
          ? 0
          : *std::max_element(predicted_per_frame.begin(), predicted_per_frame.end()),
      mean(incomplete_per_frame), static_cast<long long>(fallback));
  const double per_result = 1.0 / static_cast<double>(std::max<int64_t>(results, 1));
  std::printf("answer bytes per result: %.0f (predictions %.0f, incomplete %.0f)\n",
              static_cast<double>(answer_bytes.total) * per_result,
              static_cast<double>(answer_bytes.predictions) * per_result,
              static_cast<double>(answer_bytes.incomplete) * per_result);
  std::printf("per-frame latency (send -> result) ms: p50 %.2f p90 %.2f p99 %.2f max %.2f\n",
              progress.LatencyMs(0.5), progress.LatencyMs(0.9), progress.LatencyMs(0.99),
              progress.LatencyMs(1.0));
  if (out != nullptr) {
    std::printf("wrote %lld predictions to %s\n", static_cast<long long>(out->rows()),
                out_path.c_str());
  }
  std::printf("\n%s%s\n", kRmseTableHeader, model_rmse.Row("model").c_str());
  if (fallback_rmse.n() > 0) std::printf("%s\n", fallback_rmse.Row("fallback").c_str());
  if (!offline_model.empty()) {
    // The dataset builder's pieces of the same frames, every vehicle, all lanes.
    absl::StatusOr<LoadedModel> offline = LoadModelFile(offline_model);
    if (!offline.ok()) {
      return Fail(kWho, absl::StrCat("--offline_model: ", offline.status().message()));
    }
    std::vector<Ego> egos;
    for (const NgsimTrack& t : rec.tracks) egos.push_back(Ego{&t, -1});
    PieceOptions options;
    options.egos = EgoMode::kEveryVehicle;
    options.first_frame = first;
    options.last_frame = last;
    options.lanes.clear();
    for (const NgsimRow& row : rec.rows) options.lanes.insert(row.lane);
    Dataset pieces;
    PieceStats stats;
    ExtractPieces(rec, frames, egos, options, 0, 0, &pieces, &stats, nullptr);
    std::vector<float> futures(pieces.size() * kFutureFloats);
    if (absl::Status s = offline->predictor->Predict(pieces.scenes, absl::MakeSpan(futures));
        !s.ok()) {
      return Fail(kWho, std::string(s.message()));
    }
    HorizonRmse offline_rmse;
    for (size_t i = 0; i < pieces.size(); ++i) {
      offline_rmse.AddPiece(futures.data() + i * kFutureFloats, pieces.future(i));
    }
    std::printf("%s\n",
                offline_rmse
                    .Row(absl::StrCat("offline pieces, ", ArchitectureName(offline->architecture),
                                      " ", offline->version.substr(0, 12)))
                    .c_str());
  }
  if (status.error_code() == grpc::StatusCode::UNAVAILABLE && last_answered < last) {
    // Every replica is draining or gone: what was answered is above, the rest is to be sent to
    // a serving one (a new stream starts its tracks afresh).
    return Fail(kWho,
                absl::StrCat("the server ended the stream after frame ", last_answered, " (",
                             Describe(status), "); reconnect and replay the rest with --frames ",
                             last_answered + 1, "-", last));
  }
  if (!status.ok()) return Fail(kWho, Describe(status));
  return 0;
}

int Score(const std::vector<std::string>&) {
  const std::string path = absl::GetFlag(FLAGS_predictions);
  if (path.empty()) return UsageError(kScoreWho, "--predictions FILE is required");
  const absl::StatusOr<TrackInput> input = TrackInputFromFlags();
  if (!input.ok()) return UsageError(kScoreWho, input.status().message());
  const std::string& ngsim = input->path;
  const absl::StatusOr<int32_t> period = ParsePeriod();
  if (!period.ok()) return UsageError(kScoreWho, period.status().message());

  absl::StatusOr<std::vector<PredictionRow>> rows = ReadPredictions(path);
  if (!rows.ok()) return Fail(kScoreWho, absl::StrCat("--predictions: ", rows.status().message()));
  absl::StatusOr<NgsimFile> file = ReadRecordings(*input, *period);
  if (!file.ok()) return Fail(kScoreWho, std::string(file.status().message()));
  const NgsimRecording& rec = file->recordings[*period];
  HorizonRmse model_rmse;
  HorizonRmse fallback_rmse;
  const int64_t n = static_cast<int64_t>(rows->size());
  int64_t fallback = 0;
  for (const PredictionRow& row : *rows) {
    fallback += row.fallback;
    (row.fallback ? fallback_rmse : model_rmse).Add(rec, row.vehicle, row.frame, row.future);
  }
  std::printf("scored %s: %lld predictions (model %lld, fallback %lld) against %s\n", path.c_str(),
              static_cast<long long>(n), static_cast<long long>(n - fallback),
              static_cast<long long>(fallback), ngsim.c_str());
  std::printf("\n%s%s\n", kRmseTableHeader, model_rmse.Row("model").c_str());
  if (fallback_rmse.n() > 0) std::printf("%s\n", fallback_rmse.Row("fallback").c_str());
  return 0;
}

}  // namespace

Command ReplayCommand() {
  std::vector<std::string> flags = {
      "ngsim",      "sumo_fcd",       "sumo_median_y", "sumo_lane_width",
      "rate",       "frames",         "period",        "location",
      "model",      "fallback_model", "offline_model", "out",
      "out_format", "progress",       "reconnects",    "wire"};
  for (std::string& name : ConnectionFlagNames()) {
    if (name != "timeout") flags.push_back(std::move(name));
  }
  return {"replay",
          "stream an NGSIM or SUMO FCD file to SceneStream and report RMSE, vehicles per frame "
          "and latency",
          "usage: trajpred-client replay --ngsim FILE|--sumo_fcd FILE [--rate 1x|Nx|max|lockstep] "
          "[--frames A-B] "
          "[--out FILE.csv|FILE.jsonl] [--wire typed|packed] [flags]\n"
          "Streams every vehicle of every frame to SceneStream and reports RMSE at 1-5 s against\n"
          "the file's own future, vehicles predicted per frame and per-frame latency. The stream\n"
          "has no deadline: it lasts as long as the file. --out saves every prediction, one row\n"
          "per vehicle and frame (columns: see --out; JSON Lines has \"future\": [[x, y] x 10]\n"
          "and \"neighbours\": [9 ids] instead of the numbered columns); `trajpred-client score`\n"
          "computes the same RMSE from that file. A stream that ends UNAVAILABLE (its replica\n"
          "stopped) is reopened on a replica of --target and goes on from the next frame; the\n"
          "report counts the frames lost and when predictions resumed (--reconnects).",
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
