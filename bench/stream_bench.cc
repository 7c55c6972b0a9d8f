// SceneStream throughput and per-frame latency on the shared US-101 chunk (docs/BENCHMARKS.md,
// "## Streaming"). An in-process trajpred server (registry, inference queue, SceneStream on
// 127.0.0.1) is fed the chunk's frames over gRPC, lockstep (each frame after the previous
// result: the sustained rate and the latency of one frame) and at max rate (the client never
// waits: how many frames are skipped). Anchor, same run: the same frames through StreamTracks and
// the predictor directly, without gRPC or threads.
//   stream_bench [--ngsim=FILE] [--frames=A-B] [--model=PATH] [--workers=N] [--repeat=N]
//                [--write_model=PATH]   (keeps the InitParams weights file used when no --model)
//                [--empty_slots]        (those weights say they were trained with empty slots)
// With --scale=N,N,...: instead, a synthetic 10 Hz feed of N vehicles a frame (8 lanes, every
// vehicle answered once its 3 s history exists), paced at --scale_hz, through servers with 1 and
// with --workers inference workers, in each precision of --scale_precision: frame latency p50/p99
// against vehicles per frame, how many of the vehicles sent were answered, and which sizes keep
// up with 10 Hz; packed frames and answers unless --scale_wire=typed. Anchors, same run and
// precision: the server's stages on the same frames in-process, one after the other (decode and
// StreamTracks, the scenes, the predictor on one thread and split over --workers threads, the
// answers).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/status/statusor.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "bench/synthetic_frames.h"
#include "client/replay_frames.h"
#include "grpcpp/grpcpp.h"
#include "model/core/architecture.h"
#include "model/core/model_params.h"
#include "model/kernels/isa.h"
#include "model/tracks/frame_index.h"
#include "model/tracks/ngsim_reader.h"
#include "model/weights/model_file.h"
#include "model/weights/safetensors.h"
#include "proto/codec/stream_codec.h"
#include "server/server.h"
#include "server/stream/stream_tracks.h"
#include "trajpred/v1/stream.grpc.pb.h"
#include "util/file_io.h"
#include "util/flags.h"

ABSL_FLAG(std::string, ngsim, TRAJPRED_SHARED_DATA_DIR "/ngsim/us101-0750am-0805am-first65535.csv",
          "the NGSIM CSV whose first recording is replayed");
ABSL_FLAG(std::string, frames, "8-540", "A-B: the frames replayed");
ABSL_FLAG(
    std::string, model, "",
    "the weights to serve, any architecture (default: InitParams cnn_lstm weights, written to "
    "--write_model)");
ABSL_FLAG(std::string, write_model, "",
          "where the InitParams weights go when no --model (default: a temporary file)");
ABSL_FLAG(bool, empty_slots, false,
          "the InitParams weights (no --model) say they were trained with empty slots, so that "
          "every vehicle with its own 3 s history is predicted");
ABSL_FLAG(int32_t, workers, 2, "the server's inference threads, 1-256");
ABSL_FLAG(int32_t, repeat, 3, "runs of each measurement, 1-1000");
ABSL_FLAG(std::vector<std::string>, scale, {},
          "vehicles per synthetic frame, comma-separated (e.g. 100,500,1000,2000,5000): measures "
          "frame latency against frame size instead of replaying --ngsim");
ABSL_FLAG(int32_t, scale_frames, 30, "with --scale: frames measured per size, 1-100000");
ABSL_FLAG(std::vector<std::string>, scale_precision, {"fp32"},
          "with --scale: the precisions served side by side, fp32 and/or bf16 (bf16 needs "
          "AVX512_BF16)");
ABSL_FLAG(double, scale_hz, 10,
          "with --scale: the feed's rate, 0-1000 frames/s (0: each frame sent as soon as the "
          "previous answer came)");
ABSL_FLAG(std::string, scale_wire, "packed",
          "with --scale: typed or packed (frames as packed_vehicles, answers as packed_results "
          "and packed_incomplete)");

namespace trajpred {
namespace {

namespace v1 = trajpred::v1;
using Clock = std::chrono::steady_clock;

double Ms(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

double Pct(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t rank = static_cast<size_t>(std::ceil(p * static_cast<double>(v.size())));
  return v[std::clamp<size_t>(rank, 1, v.size()) - 1];
}

int Fail(const std::string& what) {
  std::fprintf(stderr, "stream_bench: %s\n", what.c_str());
  return 1;
}

struct Latency {
  double p50 = 0;
  double p99 = 0;
};

Latency Of(const std::vector<double>& ms) { return {Pct(ms, .5), Pct(ms, .99)}; }

// How many of the vehicles sent were answered by the model, over the measured frames.
struct Answered {
  int64_t answered = 0;
  int64_t sent = 0;
  int frames = 0;
  int complete_frames = 0;  // frames whose every vehicle was answered

  void Add(int64_t a, int64_t s) {
    answered += a;
    sent += s;
    ++frames;
    if (a == s) ++complete_frames;
  }
};

struct StreamRun {
  Latency latency;
  Answered answered;
};

// Frames 0..kHistoryFrames−1 build the 3 s histories (the first frame whose vehicles all have
// one is frame 30, at 3.0 s); the next `frames` are measured.
constexpr int kHistoryFrames = 30;

// With hz > 0 the measured frames are paced: frame i is due at its tick (start + i / hz), sent
// then or, when the previous answer came later, as soon as it came, and its latency runs from
// the tick, so a server that falls behind a live feed shows it in the latency. hz = 0: each
// frame is sent when the previous answer came (back to back) and timed from its sending.
absl::StatusOr<StreamRun> StreamLatency(v1::SceneStream::Stub& stub, int vehicles, int frames,
                                        bool packed, double hz) {
  grpc::ClientContext ctx;
  auto stream = stub.StreamScene(&ctx);
  if (packed) {
    v1::StreamRequest config;
    config.mutable_config()->set_packed_results(true);
    config.mutable_config()->set_packed_incomplete(true);
    if (!stream->Write(config)) return absl::UnavailableError("scale: the stream broke");
  }
  std::vector<double> lat;
  StreamRun run;
  Clock::time_point start;
  for (int f = 0; f < kHistoryFrames + frames; ++f) {
    const v1::StreamRequest r = SyntheticFrame(f, vehicles, packed);
    const int measured = f - kHistoryFrames;
    if (measured == 0) start = Clock::now();
    Clock::time_point t0 = Clock::now();
    if (hz > 0 && measured >= 0) {
      const Clock::time_point due = start + std::chrono::duration_cast<Clock::duration>(
                                                std::chrono::duration<double>(measured / hz));
      std::this_thread::sleep_until(due);
      t0 = due;
    }
    v1::FrameResult res;
    if (!stream->Write(r) || !stream->Read(&res)) {
      return absl::UnavailableError("scale: the stream broke");
    }
    if (res.has_error()) return absl::InternalError(res.error().message());
    if (measured < 0) continue;
    lat.push_back(Ms(Clock::now() - t0));
    run.answered.Add(packed ? res.packed_predictions().count() : res.predictions_size(), vehicles);
  }
  stream->WritesDone();
  if (grpc::Status s = stream->Finish(); !s.ok()) {
    return absl::UnavailableError(absl::StrCat("scale: ", s.error_message()));
  }
  run.latency = Of(lat);
  return run;
}

// The metadata of the InitParams weights file (--empty_slots).
std::map<std::string, std::string> InitMetadata() {
  std::map<std::string, std::string> metadata = {{"seed", "1"}, {"note", "InitParams, untrained"}};
  if (absl::GetFlag(FLAGS_empty_slots)) metadata[kEmptySlotsKey] = kEmptySlotsTrained;
  return metadata;
}

struct AnchorRun {
  // The server's stages of a frame, in-process and one after the other, p50 ms: the frame
  // decoded and ingested, the tracks' snapshot, the scenes (neighbour search), the predictor
  // on one thread, the answers added and the result serialised as gRPC would.
  double ingest = 0, snapshot = 0, scenes = 0, predictor = 0, answers = 0;
  double predictor_all = 0;  // the predictor with the scenes split evenly over `threads` threads
  Latency total;             // the stages with the predictor split, per frame
  Answered answered;
};

// A frame's way through the server without gRPC, the queue or the worker hand-offs: what the
// streamed frame would take if the only cost were the stages' own.
AnchorRun AnchorLatency(const LoadedModel& model, int vehicles, int frames, int threads,
                        bool packed) {
  server::StreamTracksOptions options;
  options.max_vehicles = vehicles;
  options.max_tracked = vehicles * 4;  // as the server sets it
  server::StreamTracks tracks(options);
  std::vector<double> ingest, snapshot, scenes, one, all, answers, total;
  std::vector<float> futures;
  v1::ModelRef ref;
  ref.set_name(std::string(ArchitectureName(model.architecture)));
  ref.set_version(model.version);
  const api::ResultForm form{packed, packed};
  AnchorRun run;
  for (int f = 0; f < kHistoryFrames + frames; ++f) {
    const v1::StreamRequest r = SyntheticFrame(f, vehicles, packed);
    const Clock::time_point t0 = Clock::now();
    server::StreamFrameIn in;
    if (!api::DecodeFrame(r.frame(), vehicles, &in).ok() || !tracks.Ingest(in).ok()) std::abort();
    if (f < kHistoryFrames) continue;
    const Clock::time_point t1 = Clock::now();
    const server::StreamSnapshot snap = tracks.Snapshot();
    const Clock::time_point t2 = Clock::now();
    const server::StreamBatch b = server::BuildStreamBatch(snap, SlotUseOf(model));
    const Clock::time_point t3 = Clock::now();
    const int n = static_cast<int>(b.scene_of.size());
    futures.resize(static_cast<size_t>(n) * kFutureFloats);
    if (!model.predictor->Predict(b.scenes, b.masks, absl::MakeSpan(futures)).ok()) std::abort();
    const Clock::time_point t4 = Clock::now();
    // Contiguous shares, the last one on this thread.
    auto share = [&](int k) {
      const size_t lo = static_cast<size_t>(n) * k / threads;
      const size_t hi = static_cast<size_t>(n) * (k + 1) / threads;
      absl::Span<const SlotMask> masks;
      if (!b.masks.empty()) masks = absl::MakeConstSpan(b.masks).subspan(lo, hi - lo);
      if (!model.predictor
               ->Predict(
                   absl::MakeConstSpan(b.scenes).subspan(lo * kSceneFloats,
                                                         (hi - lo) * kSceneFloats),
                   masks,
                   absl::MakeSpan(futures).subspan(lo * kFutureFloats, (hi - lo) * kFutureFloats))
               .ok()) {
        std::abort();
      }
    };
    const Clock::time_point t5 = Clock::now();
    std::vector<std::thread> others;
    for (int k = 0; k + 1 < threads; ++k) others.emplace_back(share, k);
    share(threads - 1);
    for (std::thread& t : others) t.join();
    const Clock::time_point t6 = Clock::now();
    v1::FrameResult result;
    api::AddFrameAnswers({&b,
                          futures,
                          &ref,
                          {},
                          nullptr,
                          model.trained_range ? &*model.trained_range : nullptr,
                          nullptr},
                         form, &result);
    const std::string bytes = result.SerializeAsString();
    const Clock::time_point t7 = Clock::now();
    ingest.push_back(Ms(t1 - t0));
    snapshot.push_back(Ms(t2 - t1));
    scenes.push_back(Ms(t3 - t2));
    one.push_back(Ms(t4 - t3));
    all.push_back(Ms(t6 - t5));
    answers.push_back(Ms(t7 - t6));
    total.push_back(Ms((t3 - t0) + (t7 - t5)));
    run.answered.Add(n, vehicles);
  }
  run.ingest = Pct(ingest, .5);
  run.snapshot = Pct(snapshot, .5);
  run.scenes = Pct(scenes, .5);
  run.predictor = Pct(one, .5);
  run.predictor_all = Pct(all, .5);
  run.answers = Pct(answers, .5);
  run.total = Of(total);
  return run;
}

std::string Cell(const Latency& l) { return absl::StrFormat("%.1f / %.1f", l.p50, l.p99); }

// "answered / sent per frame (frames with every vehicle answered of those measured)".
std::string Cell(const Answered& a) {
  return absl::StrFormat(
      "%.0f / %.0f (%d of %d)", static_cast<double>(a.answered) / std::max(a.frames, 1),
      static_cast<double>(a.sent) / std::max(a.frames, 1), a.complete_frames, a.frames);
}

// The --scale table: per frame size and precision, the anchors and the streams side by side.
int RunScale(const std::string& model_path, const std::vector<int>& sizes,
             const std::vector<Precision>& precisions, int workers, int frames, int repeat,
             bool packed, double hz) {
  const int largest = *std::max_element(sizes.begin(), sizes.end());
  std::vector<int> worker_counts = {1};
  if (workers > 1) worker_counts.push_back(workers);
  struct Served {
    LoadedModel model;  // the anchor's, in the same precision
    std::vector<std::unique_ptr<server::Server>> servers;
    std::vector<std::unique_ptr<v1::SceneStream::Stub>> stubs;  // per worker count
  };
  std::vector<Served> served(precisions.size());
  for (size_t i = 0; i < precisions.size(); ++i) {
    absl::StatusOr<LoadedModel> model = LoadModelFile(model_path, precisions[i]);
    if (!model.ok()) return Fail(std::string(model.status().message()));
    served[i].model = *std::move(model);
    for (int w : worker_counts) {
      server::Server::Options options;
      options.models = {
          {std::string(ArchitectureName(served[i].model.architecture)), model_path, precisions[i]}};
      options.address = "127.0.0.1:0";
      options.metrics_address = "";
      options.workers = w;
      options.reload_interval = absl::ZeroDuration();
      options.stream_max_vehicles = largest;
      options.max_message_bytes = 64 << 20;
      absl::StatusOr<std::unique_ptr<server::Server>> s = server::Server::Start(options);
      if (!s.ok()) return Fail(std::string(s.status().message()));
      served[i].stubs.push_back(v1::SceneStream::NewStub(grpc::CreateChannel(
          absl::StrCat("127.0.0.1:", (*s)->port()), grpc::InsecureChannelCredentials())));
      served[i].servers.push_back(*std::move(s));
    }
  }
  const std::string pace =
      hz > 0 ? absl::StrFormat("paced at %g Hz, latency from each frame's tick", hz)
             : std::string("lockstep back to back, latency from each frame's sending");
  std::printf(
      "synthetic frames, 8 lanes, %d measured frames per size, model %s (%s), %s wire, %s\n",
      frames, model_path.c_str(),
      std::string(ArchitectureName(served[0].model.architecture)).c_str(),
      packed ? "packed" : "typed", pace.c_str());
  std::printf(
      "| vehicles/frame | precision | answered / sent per frame (frames all answered) | "
      "anchor, in-process p50 ms: ingest · snapshot · scenes · predictor 1 thread (%d threads) "
      "· answers | anchor total, %d threads, p50 / p99 ms | stream, 1 worker | stream, %d workers "
      "| p99 < 100 ms, every vehicle (%d workers) |\n|---|---|---|---|---|---|---|---|\n",
      workers, workers, workers, workers);
  for (int rep = 0; rep < repeat; ++rep) {
    for (int n : sizes) {
      for (size_t i = 0; i < precisions.size(); ++i) {
        const AnchorRun anchor = AnchorLatency(served[i].model, n, frames, workers, packed);
        std::vector<StreamRun> streams;
        for (auto& stub : served[i].stubs) {
          absl::StatusOr<StreamRun> run = StreamLatency(*stub, n, frames, packed, hz);
          if (!run.ok()) return Fail(std::string(run.status().message()));
          streams.push_back(*run);
        }
        const StreamRun& many = streams.back();
        // The anchor answers the same scenes; a difference would be the server's to explain.
        std::string answered = Cell(many.answered);
        if (anchor.answered.answered != many.answered.answered) {
          absl::StrAppend(&answered, ", in-process ", anchor.answered.answered / frames);
        }
        const bool goal =
            many.latency.p99 < 100 && many.answered.complete_frames == many.answered.frames;
        std::printf(
            "| %d | %s | %s | %.1f · %.1f · %.1f · %.1f (%.1f) · %.1f | %s | %s | %s | %s |\n", n,
            std::string(PrecisionName(precisions[i])).c_str(), Cell(many.answered).c_str(),
            anchor.ingest, anchor.snapshot, anchor.scenes, anchor.predictor, anchor.predictor_all,
            anchor.answers, Cell(anchor.total).c_str(), Cell(streams.front().latency).c_str(),
            workers > 1 ? Cell(many.latency).c_str() : "–", goal ? "yes" : "no");
        std::fflush(stdout);
      }
    }
  }
  for (Served& s : served) {
    for (auto& server : s.servers) server->Shutdown();
  }
  return 0;
}

int Run(int argc, char** argv) {
  constexpr char kProgram[] = "stream_bench";
  const std::vector<std::string> positional = ParseFlagsOrExit(
      argc, argv, kProgram,
      "usage: stream_bench [flags]\nSceneStream throughput and latency on the shared US-101 "
      "chunk (docs/BENCHMARKS.md).");
  if (!positional.empty()) {
    return UsageError(
        kProgram, absl::StrCat("takes no positional arguments, got '", positional.front(), "'"));
  }
  const std::string ngsim = absl::GetFlag(FLAGS_ngsim);
  std::string model_path = absl::GetFlag(FLAGS_model);
  const std::string write_model = absl::GetFlag(FLAGS_write_model);
  const std::string frames_flag = absl::GetFlag(FLAGS_frames);
  const int workers = absl::GetFlag(FLAGS_workers);
  const int repeat = absl::GetFlag(FLAGS_repeat);
  if (workers < 1 || workers > 256) {
    return UsageError(kProgram, absl::StrCat("--workers must be between 1 and 256, got ", workers));
  }
  if (repeat < 1 || repeat > 1000) {
    return UsageError(kProgram, absl::StrCat("--repeat must be between 1 and 1000, got ", repeat));
  }
  const std::vector<std::string> scale = absl::GetFlag(FLAGS_scale);
  const int scale_frames = absl::GetFlag(FLAGS_scale_frames);
  std::vector<int> sizes;
  for (const std::string& v : scale) {
    int n = 0;
    if (!absl::SimpleAtoi(v, &n) || n < 1 || n > 100000) {
      return UsageError(
          kProgram, absl::StrCat("--scale holds vehicle counts from 1 to 100000, got '", v, "'"));
    }
    sizes.push_back(n);
  }
  if (scale_frames < 1 || scale_frames > 100000) {
    return UsageError(
        kProgram, absl::StrCat("--scale_frames must be between 1 and 100000, got ", scale_frames));
  }
  std::vector<Precision> precisions;
  for (const std::string& v : absl::GetFlag(FLAGS_scale_precision)) {
    absl::StatusOr<Precision> p = ParsePrecision(v);
    if (!p.ok())
      return UsageError(kProgram, absl::StrCat("--scale_precision: ", p.status().message()));
    precisions.push_back(*p);
  }
  if (precisions.empty()) return UsageError(kProgram, "--scale_precision names no precision");
  const double scale_hz = absl::GetFlag(FLAGS_scale_hz);
  if (!(scale_hz >= 0 && scale_hz <= 1000)) {
    return UsageError(kProgram,
                      absl::StrCat("--scale_hz must be between 0 and 1000, got ", scale_hz));
  }
  const std::string scale_wire = absl::GetFlag(FLAGS_scale_wire);
  if (scale_wire != "typed" && scale_wire != "packed") {
    return UsageError(kProgram,
                      absl::StrCat("--scale_wire is typed or packed, got '", scale_wire, "'"));
  }
  if (!sizes.empty()) {
    if (model_path.empty()) {
      model_path =
          write_model.empty()
              ? (std::filesystem::temp_directory_path() / "stream_bench_init.safetensors").string()
              : write_model;
      if (absl::Status s =
              SaveModelFile(model_path, InitParams(Architecture::kCnnLstm, 1), InitMetadata());
          !s.ok()) {
        return Fail(std::string(s.message()));
      }
    }
    return RunScale(model_path, sizes, precisions, workers, scale_frames, repeat,
                    scale_wire == "packed", scale_hz);
  }
  absl::StatusOr<std::string> bytes = ReadFileBytes(ngsim);
  if (!bytes.ok()) return Fail(std::string(bytes.status().message()));
  absl::StatusOr<TrackFile> file = ParseNgsim(ngsim, *bytes, {});
  if (!file.ok()) return Fail(std::string(file.status().message()));
  const Recording& rec = file->recordings.front();
  const FrameIndex index(rec);
  std::vector<std::string> ab = absl::StrSplit(frames_flag, '-');
  int32_t first = 0;
  int32_t last = 0;
  if (ab.size() != 2 || !absl::SimpleAtoi(ab[0], &first) || !absl::SimpleAtoi(ab[1], &last) ||
      first > last) {
    return UsageError(kProgram,
                      absl::StrCat("--frames is A-B with A <= B, got '", frames_flag, "'"));
  }
  if (model_path.empty()) {
    model_path =
        write_model.empty()
            ? (std::filesystem::temp_directory_path() / "stream_bench_init.safetensors").string()
            : write_model;
    if (absl::Status s =
            SaveModelFile(model_path, InitParams(Architecture::kCnnLstm, 1), InitMetadata());
        !s.ok()) {
      return Fail(std::string(s.message()));
    }
  }
  std::vector<v1::StreamRequest> requests;
  int64_t vehicles = 0;
  for (int32_t f = first; f <= last; ++f) {
    v1::StreamRequest r;
    *r.mutable_frame() = client::NgsimSceneFrame(index, f);
    vehicles += r.frame().vehicles_size();
    requests.push_back(std::move(r));
  }
  const int n = static_cast<int>(requests.size());

  // The anchor runs the same weights in-process.
  absl::StatusOr<LoadedModel> served = LoadModelFile(model_path);
  if (!served.ok()) return Fail(std::string(served.status().message()));
  server::Server::Options options;
  options.models = {{"cnn_lstm", model_path}};
  options.address = "127.0.0.1:0";
  options.metrics_address = "";
  options.workers = workers;
  options.reload_interval = absl::ZeroDuration();
  absl::StatusOr<std::unique_ptr<server::Server>> server = server::Server::Start(options);
  if (!server.ok()) return Fail(std::string(server.status().message()));
  auto stub = v1::SceneStream::NewStub(grpc::CreateChannel(
      absl::StrCat("127.0.0.1:", (*server)->port()), grpc::InsecureChannelCredentials()));

  std::printf("frames %d-%d (%d frames, %.1f vehicles/frame), model %s (%s), workers %d\n", first,
              last, n, static_cast<double>(vehicles) / n, model_path.c_str(),
              std::string(ArchitectureName(served->architecture)).c_str(), workers);
  std::printf(
      "| run | frames/s predicted | x real time | predicted vehicles/frame | "
      "latency p50 ms | p90 | p99 | max | skipped |\n|---|---|---|---|---|---|---|---|---|\n");
  for (int rep = 0; rep < repeat; ++rep) {
    // Anchor: the same frames, in-process, no gRPC.
    {
      server::StreamTracks tracks;
      std::vector<double> lat;
      std::vector<float> futures;
      int64_t predicted = 0;
      const Clock::time_point start = Clock::now();
      for (const v1::StreamRequest& r : requests) {
        const Clock::time_point t0 = Clock::now();
        server::StreamFrameIn in;
        in.frame_id = r.frame().frame_id();
        in.time_us = r.frame().time_us();
        for (const v1::VehicleObservation& v : r.frame().vehicles())
          in.vehicles.push_back({v.id(), v.lane(), v.x(), v.y()});
        if (!tracks.Ingest(in).ok()) return Fail("anchor: a frame was refused");
        server::StreamBatch b = tracks.Build(SlotUseOf(*served));
        futures.resize(b.scene_of.size() * kFutureFloats);
        if (!served->predictor->Predict(b.scenes, b.masks, absl::MakeSpan(futures)).ok())
          return Fail("anchor: predict failed");
        predicted += static_cast<int64_t>(b.scene_of.size());
        lat.push_back(Ms(Clock::now() - t0));
      }
      const double s = std::chrono::duration<double>(Clock::now() - start).count();
      std::printf(
          "| anchor: in-process, no gRPC | %.0f | %.0f | %.1f | %.2f | %.2f | %.2f | %.2f | - |\n",
          n / s, n / s / 10, static_cast<double>(predicted) / n, Pct(lat, .5), Pct(lat, .9),
          Pct(lat, .99), Pct(lat, 1));
    }
    // Lockstep over gRPC.
    {
      grpc::ClientContext ctx;
      auto stream = stub->StreamScene(&ctx);
      std::vector<double> lat;
      int64_t predicted = 0;
      const Clock::time_point start = Clock::now();
      for (const v1::StreamRequest& r : requests) {
        const Clock::time_point t0 = Clock::now();
        v1::FrameResult res;
        if (!stream->Write(r) || !stream->Read(&res)) return Fail("lockstep: the stream broke");
        predicted += res.predictions_size();
        lat.push_back(Ms(Clock::now() - t0));
      }
      const double s = std::chrono::duration<double>(Clock::now() - start).count();
      stream->WritesDone();
      if (!stream->Finish().ok()) return Fail("lockstep: the stream failed");
      std::printf("| SceneStream lockstep | %.0f | %.0f | %.1f | %.2f | %.2f | %.2f | %.2f | 0 |\n",
                  n / s, n / s / 10, static_cast<double>(predicted) / n, Pct(lat, .5), Pct(lat, .9),
                  Pct(lat, .99), Pct(lat, 1));
    }
    // Max rate: the client sends without waiting; results are read as they come.
    {
      grpc::ClientContext ctx;
      auto stream = stub->StreamScene(&ctx);
      std::vector<Clock::time_point> sent(n);
      const Clock::time_point start = Clock::now();
      std::thread writer([&] {
        for (int i = 0; i < n; ++i) {
          sent[i] = Clock::now();
          if (!stream->Write(requests[i])) break;
        }
        stream->WritesDone();
      });
      std::vector<double> lat;
      int64_t results = 0;
      int64_t skipped = 0;
      int64_t predicted = 0;
      v1::FrameResult res;
      Clock::time_point end = start;
      std::vector<std::pair<int64_t, Clock::time_point>> got;
      while (stream->Read(&res)) {
        got.emplace_back(res.frame_id(), Clock::now());
        ++results;
        skipped += res.skipped_frames();
        predicted += res.predictions_size();
      }
      end = Clock::now();
      writer.join();
      for (const auto& [id, at] : got) lat.push_back(Ms(at - sent[id - first]));
      if (!stream->Finish().ok()) return Fail("max: the stream failed");
      const double s = std::chrono::duration<double>(end - start).count();
      // Not a throughput figure: the client outruns the server, which predicts only the newest
      // frame each time it is free; this row shows how much is skipped and the latency kept.
      std::printf(
          "| SceneStream max rate: %d frames sent in %.2f s, %lld results | - | - | %.1f | "
          "%.2f | %.2f | %.2f | %.2f | %lld |\n",
          n, s, static_cast<long long>(results),
          results ? static_cast<double>(predicted) / results : 0.0, Pct(lat, .5), Pct(lat, .9),
          Pct(lat, .99), Pct(lat, 1), static_cast<long long>(skipped));
    }
  }
  (*server)->Shutdown();
  return 0;
}

}  // namespace
}  // namespace trajpred

int main(int argc, char** argv) { return trajpred::Run(argc, argv); }
