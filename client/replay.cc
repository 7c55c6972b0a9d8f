#include "client/replay.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "client/connection.h"
#include "client/replay_frames.h"
#include "client/shared_flags.h"
#include "model/ngsim/ngsim_reader.h"
#include "model/ngsim/pieces.h"
#include "model/weights/model_file.h"
#include "model/weights/safetensors.h"
#include "trajpred/v1/stream.grpc.pb.h"
#include "util/file_io.h"

ABSL_FLAG(std::string, rate, "1x",
          "1x (real time), Nx (N times real time), max (as fast as possible; frames the server "
          "cannot keep up with are skipped) or lockstep (each frame after the previous result)");
ABSL_FLAG(std::string, frames, "",
          "A-B: replay NGSIM frames A to B inclusive (default: the whole period)");
ABSL_FLAG(std::string, location, "us-101", "combined CSVs: the location to replay");
ABSL_FLAG(std::string, fallback_model, "",
          "answer incomplete neighbourhoods with this model (e.g. constant_velocity)");
ABSL_FLAG(std::string, offline_model, "",
          "also run the offline pipeline (every-vehicle pieces of the same frames, all lanes) "
          "through this weights file and print its RMSE next to the stream's");

namespace trajpred::client {
namespace {

namespace v1 = trajpred::v1;
using Clock = std::chrono::steady_clock;

constexpr char kWho[] = "trajpred-client replay";

int Fail(const std::string& what) {
  std::fprintf(stderr, "%s: %s\n", kWho, what.c_str());
  return 1;
}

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

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  // Nearest rank.
  const size_t rank = static_cast<size_t>(std::ceil(p * static_cast<double>(v.size())));
  return v[std::clamp<size_t>(rank, 1, v.size()) - 1];
}

// Squared errors at 1…5 s (future indices 1, 3, 5, 7, 9) against the file's own future.
struct Rmse {
  int64_t n = 0;
  double sum[5] = {};
  void Add(const NgsimRecording& rec, const v1::VehiclePrediction& p, int32_t frame) {
    const NgsimTrack* t = rec.FindTrack(p.vehicle_id());
    if (t == nullptr || !t->has_frame(frame + kFutureFrames) || p.future().points_size() != 10) {
      return;
    }
    ++n;
    for (int h = 0; h < 5; ++h) {
      const int k = 2 * h + 1;
      const NgsimRow& r = rec.row(*t, frame + kFutureStepFrames * (k + 1));
      const double dx = p.future().points(k).x() - r.x * kMetresPerFoot;
      const double dy = p.future().points(k).y() - r.y * kMetresPerFoot;
      sum[h] += dx * dx + dy * dy;
    }
  }
  void AddPiece(const float* future, const float* truth) {
    ++n;
    for (int h = 0; h < 5; ++h) {
      const int k = 2 * h + 1;
      const double dx = (future[FutureIndex(k, 0)] - truth[FutureIndex(k, 0)]) * kMetresPerFoot;
      const double dy = (future[FutureIndex(k, 1)] - truth[FutureIndex(k, 1)]) * kMetresPerFoot;
      sum[h] += dx * dx + dy * dy;
    }
  }
  void Print(const char* who) const {
    std::printf("| %s | %lld |", who, static_cast<long long>(n));
    for (double s : sum) std::printf(" %.4f |", n ? std::sqrt(s / n) : NAN);
    std::printf("\n");
  }
};

int Replay(const std::vector<std::string>&) {
  const std::string ngsim = absl::GetFlag(FLAGS_ngsim);
  if (ngsim.empty()) return UsageError(kWho, "--ngsim FILE is required");
  const std::string rate = absl::GetFlag(FLAGS_rate);
  const absl::StatusOr<Pace> pace = ParseRate(rate);
  if (!pace.ok()) return UsageError(kWho, pace.status().message());
  const absl::StatusOr<std::optional<std::pair<int32_t, int32_t>>> range =
      ParseFrames(absl::GetFlag(FLAGS_frames));
  if (!range.ok()) return UsageError(kWho, range.status().message());
  const int32_t period = absl::GetFlag(FLAGS_period).value_or(0);
  if (period < 0) return UsageError(kWho, absl::StrCat("--period must be >= 0, got ", period));
  absl::StatusOr<Connection> connection = Connection::FromFlags();
  if (!connection.ok()) return UsageError(kWho, connection.status().message());
  const std::string offline_model = absl::GetFlag(FLAGS_offline_model);

  absl::StatusOr<std::string> bytes = ReadFileBytes(ngsim);
  if (!bytes.ok()) return Fail(absl::StrCat("--ngsim: ", bytes.status().message()));
  NgsimReadOptions read_options;
  read_options.location = absl::GetFlag(FLAGS_location);
  absl::StatusOr<NgsimFile> file = ParseNgsim(ngsim, *bytes, read_options);
  if (!file.ok()) return Fail(std::string(file.status().message()));
  if (period >= static_cast<int64_t>(file->recordings.size())) {
    return Fail(absl::StrCat("--period ", period, ": the file holds ", file->recordings.size(),
                             " recording period(s)"));
  }
  const NgsimRecording& rec = file->recordings[period];
  if (rec.tracks.empty()) return Fail("the recording period holds no tracks");
  const FrameIndex frames(rec);
  int32_t first = INT32_MAX;
  int32_t last = INT32_MIN;
  for (const NgsimTrack& t : rec.tracks) {
    first = std::min(first, t.first_frame);
    last = std::max(last, t.last_frame());
  }
  if (*range) {
    if ((*range)->first > last || (*range)->second < first) {
      return Fail(absl::StrCat("--frames ", absl::GetFlag(FLAGS_frames),
                               " selects no frame of the recording (frames ", first, "-", last,
                               ")"));
    }
    first = std::max(first, (*range)->first);
    last = std::min(last, (*range)->second);
  }
  if (file->report.tracks_dropped > 0) {
    std::fprintf(stderr, "note: %lld tracks with problems were dropped while reading\n",
                 static_cast<long long>(file->report.tracks_dropped));
  }

  auto stub = v1::SceneStream::NewStub(connection->NewChannel());
  grpc::ClientContext ctx;
  connection->Prepare(&ctx);
  ctx.set_deadline(std::chrono::system_clock::time_point::max());  // as long as the file lasts
  auto stream = stub->StreamScene(&ctx);
  {
    v1::StreamRequest config;
    config.mutable_config()->set_model(absl::GetFlag(FLAGS_model));
    config.mutable_config()->set_fallback_model(absl::GetFlag(FLAGS_fallback_model));
    if (!stream->Write(config)) return Fail(Describe(stream->Finish()));
  }

  const int64_t total = last - first + 1;
  std::vector<Clock::time_point> sent_at(total);
  std::mutex mu;  // guards sent_at between the writer and the reader
  std::mutex step_mu;
  std::condition_variable step_cv;
  int64_t answered_upto = first - 1;  // lockstep: the newest frame with a result
  bool reader_done = false;
  const Clock::time_point start = Clock::now();
  std::thread writer([&] {
    for (int32_t f = first; f <= last; ++f) {
      if (pace->lockstep) {
        std::unique_lock<std::mutex> lock(step_mu);
        step_cv.wait(lock, [&] { return answered_upto >= f - 1 || reader_done; });
        if (reader_done) break;
      } else if (pace->speedup > 0) {
        std::this_thread::sleep_until(start + std::chrono::microseconds(static_cast<int64_t>(
                                                  (f - first) * kNgsimFrameUs / pace->speedup)));
      }
      v1::StreamRequest r;
      *r.mutable_frame() = NgsimSceneFrame(frames, f);
      {
        std::lock_guard<std::mutex> lock(mu);
        sent_at[f - first] = Clock::now();
      }
      if (!stream->Write(r)) break;
    }
    stream->WritesDone();
  });

  std::vector<double> latency_ms;
  std::vector<double> predicted_per_frame;
  std::vector<double> incomplete_per_frame;
  int64_t fallback = 0;
  int64_t results = 0;
  int64_t skipped = 0;
  int64_t errors = 0;
  std::map<std::string, int64_t> versions;
  Rmse model_rmse;
  Rmse fallback_rmse;
  std::string first_error;
  v1::FrameResult r;
  while (stream->Read(&r)) {
    const Clock::time_point now = Clock::now();
    ++results;
    skipped += r.skipped_frames();
    const int64_t i = r.frame_id() - first;
    if (i >= 0 && i < total) {
      std::lock_guard<std::mutex> lock(mu);
      latency_ms.push_back(std::chrono::duration<double, std::milli>(now - sent_at[i]).count());
    }
    if (r.has_error()) {
      ++errors;
      if (first_error.empty()) first_error = r.error().message();
    } else {
      int64_t predicted = 0;
      for (const v1::VehiclePrediction& p : r.predictions()) {
        if (p.fallback()) {
          ++fallback;
          fallback_rmse.Add(rec, p, static_cast<int32_t>(r.frame_id()));
        } else {
          ++predicted;
          model_rmse.Add(rec, p, static_cast<int32_t>(r.frame_id()));
        }
      }
      ++versions[absl::StrCat(r.model().name(), " ", r.model().architecture(), " ",
                              r.model().version().substr(0, 12))];
      predicted_per_frame.push_back(static_cast<double>(predicted));
      incomplete_per_frame.push_back(static_cast<double>(r.incomplete_size()));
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
  const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
  grpc::Status status = stream->Finish();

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
  std::printf("per-frame latency (send -> result) ms: p50 %.2f p90 %.2f p99 %.2f max %.2f\n",
              Percentile(latency_ms, 0.5), Percentile(latency_ms, 0.9),
              Percentile(latency_ms, 0.99), Percentile(latency_ms, 1.0));
  std::printf(
      "\nRMSE (m) against the file's own future (predictions whose 5 s future is in the file):\n"
      "| predictions | n | 1 s | 2 s | 3 s | 4 s | 5 s |\n|---|---|---|---|---|---|---|\n");
  model_rmse.Print("model");
  if (fallback_rmse.n > 0) fallback_rmse.Print("fallback");
  if (!offline_model.empty()) {
    // The dataset builder's pieces of the same frames, every vehicle, all lanes.
    absl::StatusOr<LoadedModel> offline = LoadModelFile(offline_model);
    if (!offline.ok()) return Fail(absl::StrCat("--offline_model: ", offline.status().message()));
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
      return Fail(std::string(s.message()));
    }
    Rmse offline_rmse;
    for (size_t i = 0; i < pieces.size(); ++i) {
      offline_rmse.AddPiece(futures.data() + i * kFutureFloats, pieces.future(i));
    }
    offline_rmse.Print(absl::StrCat("offline pieces, ", ArchitectureName(offline->architecture),
                                    " ", offline->version.substr(0, 12))
                           .c_str());
  }
  if (!status.ok()) return Fail(Describe(status));
  return 0;
}

}  // namespace

Command ReplayCommand() {
  std::vector<std::string> flags = {"ngsim",    "rate",  "frames",         "period",
                                    "location", "model", "fallback_model", "offline_model"};
  for (std::string& name : ConnectionFlagNames()) {
    if (name != "timeout") flags.push_back(std::move(name));
  }
  return {"replay",
          "stream an NGSIM file to SceneStream and report RMSE, vehicles per frame and latency",
          "usage: trajpred-client replay --ngsim FILE [--rate 1x|Nx|max|lockstep] [--frames A-B] "
          "[flags]\n"
          "Streams every vehicle of every frame to SceneStream and reports RMSE at 1-5 s against\n"
          "the file's own future, vehicles predicted per frame and per-frame latency. The stream\n"
          "has no deadline: it lasts as long as the file.",
          std::move(flags), Replay};
}

}  // namespace trajpred::client
