// NGSIM pipeline throughput: rows/s parsed (a synthetic US-101-like file the benchmark writes
// itself, plain and gzip, and the shared chunk when present), neighbour searches/s, and
// pieces/s extracted.
//
//   ninja -C build/release ngsim_bench && build/release/bench/ngsim_bench
#include <benchmark/benchmark.h>
#include <zlib.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "absl/strings/str_format.h"
#include "model/dataset/dataset_builder.h"
#include "model/dataset/dataset_file.h"
#include "model/dataset/pieces.h"
#include "model/tracks/ngsim_reader.h"
#include "util/file_io.h"
#include "util/flags.h"

namespace trajpred {
namespace {

// Five lanes; a vehicle enters each lane every 2 s at Local_Y 0 and drives 2,000 ft at
// 42–50 ft/s with a little lateral wander; rows in the chunk's CSV shape and number widths,
// sorted by vehicle then frame. About 1.05 million rows, like one 15-minute US-101 file.
std::string SyntheticCsv() {
  std::string out =
      "Vehicle_ID,Frame_ID,Total_Frames,Global_Time,Local_X,Local_Y,Global_X,Global_Y,v_Length,"
      "v_Width,v_Class,v_Vel,v_Acc,Lane_ID,Preceding,Following,Space_Headway,Time_Headway\n";
  out.reserve(120 << 20);
  int32_t id = 0;
  for (int32_t enter = 0; enter < 9000; enter += 20) {
    for (int lane = 1; lane <= 5; ++lane) {
      ++id;
      const double speed = 4.2 + 0.2 * lane;  // ft per frame
      const int32_t frames = static_cast<int32_t>(2000 / speed);
      for (int32_t k = 0; k < frames; ++k) {
        const int32_t f = enter + k;
        const double x = 12 * (lane - 0.5) + 0.6 * std::sin(0.05 * f + id);
        const double y = speed * k;
        absl::StrAppendFormat(
            &out, "%d,%d,%d,%d,%.3f,%.3f,%.3f,%.3f,14.500,4.900,2,%.2f,0,%d,%d,%d,%.2f,%.2f\n", id,
            f, frames, int64_t{1118846980000} + 100 * int64_t{f}, x, y, 6451137.641 + x,
            1873344.962 - y, speed * 10, lane, id > 5 ? id - 5 : 0, id + 5, 40.0, 1.0);
      }
    }
  }
  return out;
}

std::string Gzip(const std::string& bytes) {
  uLongf size = compressBound(bytes.size()) + 64;
  std::string out(size, '\0');
  z_stream zs{};
  deflateInit2(&zs, 6, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY);
  zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(bytes.data()));
  zs.avail_in = static_cast<uInt>(bytes.size());
  zs.next_out = reinterpret_cast<Bytef*>(out.data());
  zs.avail_out = static_cast<uInt>(out.size());
  deflate(&zs, Z_FINISH);
  out.resize(zs.total_out);
  deflateEnd(&zs);
  return out;
}

// The synthetic file, written once to the temporary directory.
const std::string& SyntheticPath() {
  static const std::string path = [] {
    const std::string p =
        (std::filesystem::temp_directory_path() / "trajpred_ngsim_bench.csv").string();
    std::ofstream(p, std::ios::binary) << SyntheticCsv();
    return p;
  }();
  return path;
}

const std::string kChunk =
    std::string(TRAJPRED_SHARED_DATA_DIR) + "/ngsim/us101-0750am-0805am-first65535.csv";

void ParseBench(benchmark::State& state, const std::string& bytes, const std::string& name) {
  int64_t rows = 0;
  for (auto _ : state) {
    absl::StatusOr<TrackFile> file = ParseNgsim(name, bytes, {});
    if (!file.ok()) {
      state.SkipWithError(std::string(file.status().message()).c_str());
      return;
    }
    rows += file->report.rows_accepted;
    benchmark::DoNotOptimize(file->recordings.data());
  }
  state.counters["rows/s"] =
      benchmark::Counter(static_cast<double>(rows), benchmark::Counter::kIsRate);
  state.counters["rows"] = static_cast<double>(rows / state.iterations());
  state.SetBytesProcessed(static_cast<int64_t>(bytes.size()) * state.iterations());
}

void BM_ParseSyntheticCsv(benchmark::State& state) {
  static const std::string bytes = *ReadFileBytes(SyntheticPath());
  ParseBench(state, bytes, "synthetic.csv");
}
BENCHMARK(BM_ParseSyntheticCsv)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_ParseSyntheticCsvGzip(benchmark::State& state) {
  static const std::string bytes = Gzip(*ReadFileBytes(SyntheticPath()));
  ParseBench(state, bytes, "synthetic.csv.gz");
}
BENCHMARK(BM_ParseSyntheticCsvGzip)->Unit(benchmark::kMillisecond)->UseRealTime();

// From the file on disk (page cache) to tracks, as `trajpred dataset` does it.
void BM_ReadSyntheticFile(benchmark::State& state) {
  const std::string& path = SyntheticPath();  // written before the clock starts
  int64_t rows = 0;
  for (auto _ : state) {
    absl::StatusOr<std::string> bytes = ReadFileBytes(path);
    absl::StatusOr<TrackFile> file = ParseNgsim(path, *bytes, {});
    rows += file->report.rows_accepted;
  }
  state.counters["rows/s"] =
      benchmark::Counter(static_cast<double>(rows), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_ReadSyntheticFile)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_ParseSharedChunk(benchmark::State& state) {
  if (!std::filesystem::exists(kChunk)) {
    state.SkipWithError("shared chunk absent");
    return;
  }
  static const std::string bytes = *ReadFileBytes(kChunk);
  ParseBench(state, bytes, kChunk);
}
BENCHMARK(BM_ParseSharedChunk)->Unit(benchmark::kMillisecond)->UseRealTime();

const Recording& SyntheticRecording() {
  static const TrackFile* file =
      new TrackFile(*ParseNgsim("synthetic.csv", *ReadFileBytes(SyntheticPath()), {}));
  return file->recordings[0];
}

// One neighbour search in a frame of the synthetic road (~110 vehicles).
void BM_FindNeighbours(benchmark::State& state) {
  const Recording& rec = SyntheticRecording();
  static const FrameIndex* frames = new FrameIndex(rec);
  const int32_t frame = 4500;
  absl::Span<const VehicleState> vehicles = frames->at(frame);
  size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(FindNeighboursAt(vehicles, static_cast<int>(i++ % vehicles.size()),
                                              NeighbourMode::kGeometric));
  }
  state.counters["vehicles"] = static_cast<double>(vehicles.size());
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_FindNeighbours);

// Every vehicle as ego, stride as given: pieces/s including the frame index.
void BM_ExtractEveryVehicle(benchmark::State& state) {
  const Recording& rec = SyntheticRecording();
  PieceOptions o;
  o.egos = EgoMode::kEveryVehicle;
  o.stride = static_cast<int32_t>(state.range(0));
  o.lanes = {1, 2, 3, 4, 5};
  int64_t pieces = 0;
  for (auto _ : state) {
    FrameIndex frames(rec);
    std::vector<Ego> egos;
    for (const Track& t : rec.tracks) egos.push_back({&t, -1});
    Dataset d;
    PieceStats stats;
    ExtractPieces(rec, frames, egos, o, 0, 0, &d, &stats, nullptr);
    pieces += static_cast<int64_t>(d.size());
  }
  state.counters["pieces/s"] =
      benchmark::Counter(static_cast<double>(pieces), benchmark::Counter::kIsRate);
  state.counters["pieces"] = static_cast<double>(pieces / state.iterations());
}
BENCHMARK(BM_ExtractEveryVehicle)->Arg(10)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

// `trajpred dataset` on the shared chunk without writing: read, select, extract, split.
void BM_BuildSharedChunk(benchmark::State& state) {
  if (!std::filesystem::exists(kChunk)) {
    state.SkipWithError("shared chunk absent");
    return;
  }
  DatasetBuildOptions o;
  o.pieces.last_frame = 540;
  int64_t pieces = 0;
  for (auto _ : state) {
    absl::StatusOr<DatasetBuild> b = BuildDataset({{kChunk}}, o, nullptr);
    pieces += static_cast<int64_t>(b->dataset.size());
  }
  state.counters["pieces/s"] =
      benchmark::Counter(static_cast<double>(pieces), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_BuildSharedChunk)->Unit(benchmark::kMillisecond)->UseRealTime();

// Loading a dataset of the paper's size (48,150 pieces, 60 MB) with every check.
void BM_ReadDatasetFile(benchmark::State& state) {
  static const std::string path = [] {
    Dataset d;
    d.sources = {{"synthetic.csv", std::string(64, '0')}};
    const size_t n = 48150;
    d.pieces.resize(n);
    d.scenes.resize(n * kSceneFloats);
    d.futures.resize(n * kFutureFloats);
    for (size_t i = 0; i < d.scenes.size(); ++i) d.scenes[i] = static_cast<float>(i % 1000) * 0.1f;
    for (size_t i = 0; i < n; ++i) d.pieces[i].split = i % 10 < 3 ? Split::kTest : Split::kTrain;
    const std::string p = (std::filesystem::temp_directory_path() / "trajpred_bench.tpds").string();
    if (!WriteDatasetFile(p, d).ok()) std::abort();
    return p;
  }();
  for (auto _ : state) {
    absl::StatusOr<Dataset> d = ReadDatasetFile(path);
    if (!d.ok()) {
      state.SkipWithError(std::string(d.status().message()).c_str());
      return;
    }
    benchmark::DoNotOptimize(d->scenes.data());
  }
  state.SetBytesProcessed(static_cast<int64_t>(std::filesystem::file_size(path)) *
                          state.iterations());
}
BENCHMARK(BM_ReadDatasetFile)->Unit(benchmark::kMillisecond)->UseRealTime();

constexpr char kUsage[] =
    "usage: ngsim_bench [--benchmark_* flags]\nThe NGSIM pipeline's throughput: rows parsed, "
    "neighbour searches and pieces extracted per second (docs/BENCHMARKS.md).";

}  // namespace
}  // namespace trajpred

int main(int argc, char** argv) {
  // Google Benchmark would answer --help with its flags alone and refuse --version.
  trajpred::AnswerHelpOrVersion(argc, argv, "ngsim_bench", trajpred::kUsage,
                                benchmark::PrintDefaultHelp);
  benchmark::Initialize(&argc, argv);
  // What Google Benchmark left is ours: nothing but --flagfile and the like.
  trajpred::ParseFlagsOrExit(argc, argv, "ngsim_bench", trajpred::kUsage);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
