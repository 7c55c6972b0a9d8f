// SceneStream throughput and per-frame latency on the shared US-101 chunk (docs/BENCHMARKS.md,
// "## Streaming"). An in-process trajpred server (registry, inference queue, SceneStream on
// 127.0.0.1) is fed the chunk's frames over gRPC, lockstep (each frame after the previous
// result: the sustained rate and the latency of one frame) and at max rate (the client never
// waits: how many frames are skipped). Anchor, same run: the same frames through StreamTracks and
// the predictor directly, without gRPC or threads.
//   stream_bench [--ngsim=FILE] [--frames=A-B] [--model=PATH] [--workers=N] [--repeat=N]
//                [--write_model=PATH]   (keeps the InitParams weights file used when no --model)
//                [--empty_slots]        (those weights say they were trained with empty slots)
// With --scale=N,N,...: instead, synthetic frames of N vehicles (8 lanes, every vehicle complete
// once its 3 s history exists) in lockstep through a server with 1 and with --workers inference
// workers: frame latency p50/p99 against vehicles per frame, the speedup, and which sizes keep up
// with 10 Hz; the anchor is each frame's scenes through the predictor directly (one thread).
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
#include "absl/strings/str_split.h"
#include "client/replay_frames.h"
#include "grpcpp/grpcpp.h"
#include "model/core/model_params.h"
#include "model/tracks/frame_index.h"
#include "model/tracks/ngsim_reader.h"
#include "model/weights/model_file.h"
#include "model/weights/safetensors.h"
#include "server/server.h"
#include "server/stream/stream_tracks.h"
#include "trajpred/v1/stream.grpc.pb.h"
#include "util/file_io.h"
#include "util/flags.h"

ABSL_FLAG(std::string, ngsim, TRAJPRED_SHARED_DATA_DIR "/ngsim/us101-0750am-0805am-first65535.csv",
          "the NGSIM CSV whose first recording is replayed");
ABSL_FLAG(std::string, frames, "8-540", "A-B: the frames replayed");
ABSL_FLAG(std::string, model, "",
          "cnn_lstm weights to serve (default: InitParams weights, written to --write_model)");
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

// `vehicles` on 8 lanes, 20 m apart, at 25 m/s with a little lateral sway; frame k at k · 0.2 s.
v1::StreamRequest SyntheticFrame(int64_t frame_id, int vehicles) {
  v1::StreamRequest r;
  v1::SceneFrame* f = r.mutable_frame();
  f->set_frame_id(frame_id);
  f->set_time_us(frame_id * 200'000);
  const double t = static_cast<double>(frame_id) * 0.2;
  for (int i = 0; i < vehicles; ++i) {
    const int lane = 1 + i % 8;
    v1::VehicleObservation* v = f->add_vehicles();
    v->set_id(1 + i);
    v->set_lane(lane);
    v->set_x(3.7 * lane + 0.3 * std::sin(0.7 * t + i));
    v->set_y(20.0 * (i / 8) + 1.5 * lane + (25.0 + 0.01 * (i % 97)) * t);
  }
  return r;
}

struct Latency {
  double p50 = 0;
  double p99 = 0;
  double predicted = 0;  // vehicles per frame
};

// Frames 0..15 build the histories; the next `frames` are measured.
constexpr int kHistoryFrames = 16;

absl::StatusOr<Latency> StreamLatency(v1::SceneStream::Stub& stub, int vehicles, int frames) {
  grpc::ClientContext ctx;
  auto stream = stub.StreamScene(&ctx);
  std::vector<double> lat;
  int64_t predicted = 0;
  for (int f = 0; f < kHistoryFrames + frames; ++f) {
    const v1::StreamRequest r = SyntheticFrame(f, vehicles);
    const Clock::time_point t0 = Clock::now();
    v1::FrameResult res;
    if (!stream->Write(r) || !stream->Read(&res)) {
      return absl::UnavailableError("scale: the stream broke");
    }
    if (res.has_error()) return absl::InternalError(res.error().message());
    if (f < kHistoryFrames) continue;
    lat.push_back(Ms(Clock::now() - t0));
    predicted += res.predictions_size();
  }
  stream->WritesDone();
  if (grpc::Status s = stream->Finish(); !s.ok()) {
    return absl::UnavailableError(absl::StrCat("scale: ", s.error_message()));
  }
  return Latency{Pct(lat, .5), Pct(lat, .99), static_cast<double>(predicted) / frames};
}

// The metadata of the InitParams weights file (--empty_slots).
std::map<std::string, std::string> InitMetadata() {
  std::map<std::string, std::string> metadata = {{"seed", "1"}, {"note", "InitParams, untrained"}};
  if (absl::GetFlag(FLAGS_empty_slots)) metadata[kEmptySlotsKey] = kEmptySlotsTrained;
  return metadata;
}

Latency AnchorLatency(const LoadedModel& model, int vehicles, int frames) {
  server::StreamTracksOptions options;
  options.max_vehicles = vehicles;
  options.max_tracked = vehicles;
  server::StreamTracks tracks(options);
  std::vector<double> lat;
  std::vector<float> futures;
  int64_t predicted = 0;
  for (int f = 0; f < kHistoryFrames + frames; ++f) {
    const v1::StreamRequest r = SyntheticFrame(f, vehicles);
    server::StreamFrameIn in;
    in.frame_id = r.frame().frame_id();
    in.time_us = r.frame().time_us();
    for (const v1::VehicleObservation& v : r.frame().vehicles()) {
      in.vehicles.push_back({v.id(), v.lane(), v.x(), v.y()});
    }
    if (!tracks.Ingest(in).ok()) std::abort();
    if (f < kHistoryFrames) continue;
    const server::StreamBatch b = tracks.Build(SlotUseOf(model));
    futures.resize(b.scene_of.size() * kFutureFloats);
    const Clock::time_point t0 = Clock::now();
    if (!model.predictor->Predict(b.scenes, b.masks, absl::MakeSpan(futures)).ok()) std::abort();
    lat.push_back(Ms(Clock::now() - t0));
    predicted += static_cast<int64_t>(b.scene_of.size());
  }
  return Latency{Pct(lat, .5), Pct(lat, .99), static_cast<double>(predicted) / frames};
}

// The --scale table: one row per frame size.
int RunScale(const std::string& model_path, const std::vector<int>& sizes, int workers, int frames,
             int repeat) {
  absl::StatusOr<LoadedModel> model = LoadModelFile(model_path);
  if (!model.ok()) return Fail(std::string(model.status().message()));
  const int largest = *std::max_element(sizes.begin(), sizes.end());
  std::vector<std::unique_ptr<server::Server>> servers;
  std::vector<std::unique_ptr<v1::SceneStream::Stub>> stubs;
  for (int w : {1, workers}) {
    server::Server::Options options;
    options.models = {{"cnn_lstm", model_path}};
    options.address = "127.0.0.1:0";
    options.metrics_address = "";
    options.workers = w;
    options.reload_interval = absl::ZeroDuration();
    options.stream_max_vehicles = largest;
    options.max_message_bytes = 64 << 20;
    absl::StatusOr<std::unique_ptr<server::Server>> s = server::Server::Start(options);
    if (!s.ok()) return Fail(std::string(s.status().message()));
    stubs.push_back(v1::SceneStream::NewStub(grpc::CreateChannel(
        absl::StrCat("127.0.0.1:", (*s)->port()), grpc::InsecureChannelCredentials())));
    servers.push_back(*std::move(s));
  }
  std::printf("synthetic frames, 8 lanes, %d measured frames per size, model %s, lockstep\n",
              frames, model_path.c_str());
  std::printf(
      "| vehicles/frame | predicted/frame | anchor: predictor only, 1 thread, p50 / p99 ms | "
      "stream, 1 worker, p50 / p99 ms | stream, %d workers, p50 / p99 ms | speedup (p50) | "
      "keeps up with 10 Hz (p99 < 100 ms, %d workers) |\n|---|---|---|---|---|---|---|\n",
      workers, workers);
  for (int rep = 0; rep < repeat; ++rep) {
    for (int n : sizes) {
      const Latency anchor = AnchorLatency(*model, n, frames);
      absl::StatusOr<Latency> one = StreamLatency(*stubs[0], n, frames);
      if (!one.ok()) return Fail(std::string(one.status().message()));
      absl::StatusOr<Latency> many = StreamLatency(*stubs[1], n, frames);
      if (!many.ok()) return Fail(std::string(many.status().message()));
      std::printf("| %d | %.0f | %.2f / %.2f | %.2f / %.2f | %.2f / %.2f | %.2f× | %s |\n", n,
                  many->predicted, anchor.p50, anchor.p99, one->p50, one->p99, many->p50, many->p99,
                  one->p50 / many->p50, many->p99 < 100 ? "yes" : "no");
      std::fflush(stdout);
    }
  }
  for (auto& s : servers) s->Shutdown();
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
    return RunScale(model_path, sizes, workers, scale_frames, repeat);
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
