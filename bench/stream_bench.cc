// SceneStream throughput and per-frame latency on the shared US-101 chunk (docs/BENCHMARKS.md,
// "## Streaming"). An in-process trajpred server (registry, inference queue, SceneStream on
// 127.0.0.1) is fed the chunk's frames over gRPC, lockstep (each frame after the previous
// result: the sustained rate and the latency of one frame) and at max rate (the client never
// waits: how many frames are skipped). Anchor, same run: the same frames through StreamTracks and
// the predictor directly, without gRPC or threads.
//   stream_bench [--ngsim=FILE] [--frames=A-B] [--model=PATH] [--workers=N] [--repeat=N]
//                [--write_model=PATH]   (keeps the InitParams weights file used when no --model)
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "client/replay_frames.h"
#include "grpcpp/grpcpp.h"
#include "model/core/model_params.h"
#include "model/ngsim/ngsim_reader.h"
#include "model/ngsim/pieces.h"
#include "model/weights/model_file.h"
#include "model/weights/safetensors.h"
#include "server/server.h"
#include "server/stream_tracks.h"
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
ABSL_FLAG(int32_t, workers, 2, "the server's inference threads, 1-256");
ABSL_FLAG(int32_t, repeat, 3, "runs of each measurement, 1-1000");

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
  absl::StatusOr<std::string> bytes = ReadFileBytes(ngsim);
  if (!bytes.ok()) return Fail(std::string(bytes.status().message()));
  absl::StatusOr<NgsimFile> file = ParseNgsim(ngsim, *bytes, {});
  if (!file.ok()) return Fail(std::string(file.status().message()));
  const NgsimRecording& rec = file->recordings.front();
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
    if (absl::Status s = SaveModelFile(model_path, InitParams(Architecture::kCnnLstm, 1),
                                       {{"seed", "1"}, {"note", "InitParams, untrained"}});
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
        server::StreamBatch b = tracks.Build();
        futures.resize(b.scene_of.size() * kFutureFloats);
        if (!served->predictor->Predict(b.scenes, absl::MakeSpan(futures)).ok())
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
