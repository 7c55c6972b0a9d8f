// trajpred-client replay against the real server: the report on the shared chunk (with the
// offline pipeline's RMSE equal to the stream's), the progress line, the predictions file (read
// back by Python's csv and json modules and checked against the offline pieces through the same
// model), `score` on that file, and flag and file errors.

#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <map>
#include <regex>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_split.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "model/core/scene_layout.h"
#include "model/dataset/pieces.h"
#include "model/tracks/ngsim_reader.h"
#include "model/weights/model_file.h"
#include "tests/server/server_process.h"
#include "tests/server/test_models.h"
#include "util/file_io.h"

namespace trajpred::testing {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

const char kChunk[] = TRAJPRED_SHARED_DATA_DIR "/ngsim/us101-0750am-0805am-first65535.csv";

std::string RunClient(const std::string& args, int* code) {
  return RunCommand(std::string(TRAJPRED_CLIENT_BINARY) + " " + args, code);
}

// The "| who | n | …" row of an RMSE table, or "" when absent.
std::string RmseRow(const std::string& out, const std::string& who) {
  std::smatch m;
  if (!std::regex_search(out, m, std::regex("\\| " + who + " \\| \\d+ \\|[^\\n]*"))) return "";
  return m[0];
}

// Reads a predictions file with Python's own csv or json module (and pandas when installed),
// checking every row's columns and types; prints "rows N fallback F".
const char kPythonReader[] = R"(
import csv, json, sys
path, kind = sys.argv[1], sys.argv[2]
columns = (["frame", "time_us", "vehicle", "model", "version", "fallback"] +
           [c + str(k) for k in range(1, 11) for c in "xy"] +
           ["neighbour" + str(s) for s in range(9)] + ["slot_mask"])
rows = fallback = 0
if kind == "csv":
    with open(path, newline="") as f:
        reader = csv.reader(f)
        assert next(reader) == columns, "header"
        for row in reader:
            assert len(row) == len(columns), row
            [int(v) for v in row[0:3] + row[26:36]]
            [float(v) for v in row[6:26]]
            assert row[5] in ("true", "false"), row[5]
            assert row[30] == row[2], "neighbour4 is the vehicle"
            assert int(row[35]) & 16, "the slot mask holds the vehicle"
            rows += 1
            fallback += row[5] == "true"
else:
    with open(path) as f:
        for line in f:
            o = json.loads(line)
            assert list(o) == ["frame", "time_us", "vehicle", "model", "version", "fallback",
                               "future", "neighbours", "slot_mask"], list(o)
            assert len(o["future"]) == 10 and all(len(p) == 2 for p in o["future"])
            assert len(o["neighbours"]) == 9 and o["neighbours"][4] == o["vehicle"]
            assert isinstance(o["fallback"], bool)
            assert o["slot_mask"] & 16, "the slot mask holds the vehicle"
            rows += 1
            fallback += o["fallback"]
try:
    import pandas
except ImportError:
    pandas = None
if pandas is not None:
    frame = pandas.read_csv(path) if kind == "csv" else pandas.read_json(path, lines=True)
    assert len(frame) == rows and int(frame["fallback"].sum()) == fallback
print("rows", rows, "fallback", fallback)
)";

// "rows N fallback F" from kPythonReader on `path`.
std::string ReadWithPython(const std::string& dir, const std::string& path,
                           const std::string& kind) {
  const std::string script = dir + "/read_predictions.py";
  WriteFile(script, kPythonReader);
  int code = -1;
  const std::string out = RunCommand("python3 " + script + " " + path + " " + kind, &code);
  EXPECT_EQ(code, 0) << out;
  return out;
}

TEST(ReplayCli, SharedChunkReportsRmseEqualToTheOfflinePipelines) {
  if (!std::filesystem::exists(kChunk))
    GTEST_SKIP() << "the shared NGSIM chunk is absent: " << kChunk;
  const std::string dir = MakeTempDir("replay");
  const std::string path = dir + "/m.safetensors";
  WriteFile(path, ModelBytes(Architecture::kCnnLstm, 3));
  ServerProcess server({"--model", "m=" + path});
  int code = -1;
  const std::string out =
      RunClient(std::string("replay --ngsim ") + kChunk + " --frames 8-200 --rate lockstep " +
                    "--fallback_model constant_velocity --offline_model " + path + " --target " +
                    server.target(),
                &code);
  ASSERT_EQ(code, 0) << out;
  EXPECT_THAT(out, HasSubstr("frames 8-200 (193 frames"));
  EXPECT_THAT(out, HasSubstr("results 193, skipped by the server 0, frame errors 0"));
  EXPECT_THAT(out, HasSubstr("per-frame latency (send -> result) ms: p50"));
  // The stream's model row and the offline pipeline's row: same count, same RMSE.
  std::smatch model, offline;
  ASSERT_TRUE(std::regex_search(out, model, std::regex(R"(\| model \| (\d+) \|([^\n]*))"))) << out;
  ASSERT_TRUE(std::regex_search(out, offline,
                                std::regex(R"(\| offline pieces, [^|]* \| (\d+) \|([^\n]*))")))
      << out;
  EXPECT_GT(std::stoi(model[1]), 0);
  EXPECT_EQ(model[1], offline[1]);
  EXPECT_EQ(model[2], offline[2]);
  EXPECT_THAT(out, HasSubstr("| fallback |"));
  // Coverage over every lane: the model's answers within the vehicles with their own history
  // (model + fallback answers), within the frames' vehicles.
  std::smatch all;
  ASSERT_TRUE(std::regex_search(
      out, all, std::regex(R"(\| all \| (\d+) \| (\d+) \| [^|]* \| (\d+) \| [^|]* \|\n)")))
      << out;
  EXPECT_GT(std::stoi(all[2]), 0);
  EXPECT_LE(std::stoi(all[2]), std::stoi(all[3]));
  EXPECT_LE(std::stoi(all[3]), std::stoi(all[1]));
  // stderr is a pipe here: --progress=auto prints no progress line.
  EXPECT_THAT(out, Not(HasSubstr("/193 frames")));
  std::filesystem::remove_all(dir);
}

// One predictions-file row, split on commas (the test's model name and versions need no quoting).
struct Row {
  int64_t frame = 0;
  int64_t vehicle = 0;
  bool fallback = false;
  std::vector<double> future;
  std::vector<int64_t> neighbours;
};

std::vector<Row> ReadCsvRows(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFileBytes(path);
  EXPECT_TRUE(text.ok()) << text.status();
  std::vector<Row> rows;
  if (!text.ok()) return rows;
  std::vector<std::string> lines = absl::StrSplit(*text, '\n', absl::SkipEmpty());
  for (size_t i = 1; i < lines.size(); ++i) {
    std::vector<std::string> f = absl::StrSplit(lines[i], ',');
    EXPECT_EQ(f.size(), 36u) << lines[i];
    if (f.size() != 36u) continue;
    Row row;
    EXPECT_TRUE(absl::SimpleAtoi(f[0], &row.frame) && absl::SimpleAtoi(f[2], &row.vehicle));
    row.fallback = f[5] == "true";
    row.future.resize(20);
    for (int c = 0; c < 20; ++c)
      EXPECT_TRUE(absl::SimpleAtod(f[6 + c], &row.future[c])) << f[6 + c];
    row.neighbours.resize(9);
    for (int s = 0; s < 9; ++s) EXPECT_TRUE(absl::SimpleAtoi(f[26 + s], &row.neighbours[s]));
    rows.push_back(std::move(row));
  }
  return rows;
}

// The CSV of a lockstep replay: every row reads back, the counts are the report's, every
// offline piece of the frames is a model row with the same neighbours and future, and `score`
// on the file prints the replay's own RMSE rows.
TEST(ReplayCli, CsvOutHoldsEveryPredictionAndScoresLikeTheReplay) {
  if (!std::filesystem::exists(kChunk))
    GTEST_SKIP() << "the shared NGSIM chunk is absent: " << kChunk;
  const std::string dir = MakeTempDir("replay_csv");
  const std::string model_path = dir + "/m.safetensors";
  WriteFile(model_path, ModelBytes(Architecture::kCnnLstm, 3));
  ServerProcess server({"--model", "m=" + model_path});
  const std::string csv = dir + "/predictions.csv";
  int code = -1;
  const std::string out = RunClient(
      std::string("replay --ngsim ") + kChunk + " --frames 8-200 --rate lockstep --progress=on " +
          "--fallback_model constant_velocity --out " + csv + " --target " + server.target(),
      &code);
  ASSERT_EQ(code, 0) << out;
  // The last progress line, on stderr.
  EXPECT_THAT(out, HasSubstr("sent 193/193 frames, done in 0:"));
  EXPECT_THAT(out, HasSubstr(", predicted 193 ("));
  EXPECT_THAT(out, HasSubstr("/s), skipped 0, latency p50 "));

  std::smatch wrote, fallback;
  ASSERT_TRUE(std::regex_search(out, wrote, std::regex(R"(wrote (\d+) predictions to )"))) << out;
  ASSERT_TRUE(std::regex_search(out, fallback, std::regex(R"(fallback total (\d+))"))) << out;
  EXPECT_EQ(ReadWithPython(dir, csv, "csv"),
            "rows " + wrote[1].str() + " fallback " + fallback[1].str() + "\n");

  const std::vector<Row> rows = ReadCsvRows(csv);
  ASSERT_EQ(std::to_string(rows.size()), wrote[1].str());
  std::map<std::pair<int64_t, int64_t>, const Row*> model_rows;
  for (const Row& row : rows) {
    if (!row.fallback) model_rows[{row.vehicle, row.frame}] = &row;
  }
  // The offline pipeline on the same frames, in-process, with the same weights.
  absl::StatusOr<std::string> bytes = ReadFileBytes(kChunk);
  ASSERT_TRUE(bytes.ok()) << bytes.status();
  absl::StatusOr<TrackFile> file = ParseNgsim(kChunk, *bytes, {});
  ASSERT_TRUE(file.ok()) << file.status();
  const Recording& rec = file->recordings.front();
  const FrameIndex frames(rec);
  std::vector<Ego> egos;
  for (const Track& t : rec.tracks) egos.push_back(Ego{&t, -1});
  PieceOptions options;
  options.egos = EgoMode::kEveryVehicle;
  options.first_frame = 8;
  options.last_frame = 200;
  options.lanes = {1, 2, 3, 4, 5, 6, 7, 8};
  Dataset pieces;
  PieceStats stats;
  ExtractPieces(rec, frames, egos, options, 0, 0, &pieces, &stats, nullptr);
  ASSERT_GT(pieces.size(), 100u);
  absl::StatusOr<LoadedModel> model = LoadModelFile(model_path);
  ASSERT_TRUE(model.ok()) << model.status();
  std::vector<float> offline(pieces.size() * kFutureFloats);
  ASSERT_TRUE(model->predictor->Predict(pieces.scenes, absl::MakeSpan(offline)).ok());
  for (size_t i = 0; i < pieces.size(); ++i) {
    const PieceInfo& info = pieces.pieces[i];
    auto it = model_rows.find({info.vehicle_id, info.frame});
    ASSERT_NE(it, model_rows.end())
        << "no row for vehicle " << info.vehicle_id << " at frame " << info.frame;
    const Row& row = *it->second;
    for (int s = 0; s < kSlots; ++s) EXPECT_EQ(row.neighbours[s], info.neighbour_ids[s]) << s;
    const TrackRow& now = rec.row(*rec.FindTrack(info.vehicle_id), info.frame);
    const float* o = offline.data() + i * kFutureFloats;
    for (int k = 0; k < kFuturePoints; ++k) {
      ASSERT_NEAR(row.future[2 * k], (now.x + o[FutureIndex(k, 0)]) * kMetresPerFoot, 1e-4);
      ASSERT_NEAR(row.future[2 * k + 1], (now.y + o[FutureIndex(k, 1)]) * kMetresPerFoot, 1e-4);
    }
  }

  const std::string score =
      RunClient("score --predictions " + csv + " --ngsim " + std::string(kChunk), &code);
  ASSERT_EQ(code, 0) << score;
  EXPECT_THAT(score, HasSubstr("predictions (model "));
  ASSERT_NE(RmseRow(out, "model"), "") << out;
  ASSERT_NE(RmseRow(out, "fallback"), "") << out;
  EXPECT_EQ(RmseRow(score, "model"), RmseRow(out, "model"));
  EXPECT_EQ(RmseRow(score, "fallback"), RmseRow(out, "fallback"));
  // The model row counts exactly the offline pieces (the predictions with a 5 s future).
  EXPECT_THAT(RmseRow(score, "model"), HasSubstr("| model | " + std::to_string(pieces.size())));
  std::filesystem::remove_all(dir);
}

// At real time the progress line comes every five seconds with the time left (without a progress
// line, one line at the start states the duration), and the JSON Lines file reads back and scores
// like the replay.
TEST(ReplayCli, JsonLinesOutAndProgressLinesAtRealTime) {
  if (!std::filesystem::exists(kChunk))
    GTEST_SKIP() << "the shared NGSIM chunk is absent: " << kChunk;
  const std::string dir = MakeTempDir("replay_jsonl");
  const std::string model_path = dir + "/m.safetensors";
  WriteFile(model_path, ModelBytes(Architecture::kCnnLstm, 3));
  ServerProcess server({"--model", "m=" + model_path});
  // Not named .jsonl: the format is given.
  const std::string jsonl = dir + "/predictions.out";
  int code = -1;
  const std::string out = RunClient(std::string("replay --ngsim ") + kChunk +
                                        " --frames 300-359 --rate 1x --progress=on " +
                                        "--fallback_model constant_velocity --out_format=jsonl " +
                                        "--out " + jsonl + " --target " + server.target(),
                                    &code);
  ASSERT_EQ(code, 0) << out;
  // 60 frames take 5.9 s: one line on the way (after 5 s, about 50 frames sent), then the last.
  EXPECT_TRUE(std::regex_search(
      out, std::regex(R"((?:^|\n)sent [3-6]\d/60 frames, ETA 0:0[0-3], predicted \d+ )"
                      R"(\([\d.]+/s\), skipped \d+, latency p50 [\d.]+ ms p99 [\d.]+ ms\n)")))
      << out;
  EXPECT_THAT(out, HasSubstr("sent 60/60 frames, done in 0:0"));
  EXPECT_THAT(out, Not(HasSubstr("replaying 60 frames")));
  // Off a terminal, --progress=auto prints no progress line: a replay at a finite rate then says
  // at the start how long its schedule takes, where it used to run that long without a word.
  const std::string quiet = RunClient(std::string("replay --ngsim ") + kChunk +
                                          " --frames 300-310 --rate 1x --target " + server.target(),
                                      &code);
  ASSERT_EQ(code, 0) << quiet;
  EXPECT_THAT(quiet, HasSubstr("replaying 11 frames at 1x: about 0:01 (--progress=on prints "
                               "progress)\n"));
  EXPECT_THAT(quiet, Not(HasSubstr("/11 frames")));

  std::smatch wrote, fallback;
  ASSERT_TRUE(std::regex_search(out, wrote, std::regex(R"(wrote (\d+) predictions to )"))) << out;
  ASSERT_TRUE(std::regex_search(out, fallback, std::regex(R"(fallback total (\d+))"))) << out;
  EXPECT_GT(std::stoi(wrote[1]), 0);
  EXPECT_EQ(ReadWithPython(dir, jsonl, "jsonl"),
            "rows " + wrote[1].str() + " fallback " + fallback[1].str() + "\n");

  const std::string score =
      RunClient("score --predictions " + jsonl + " --ngsim " + std::string(kChunk), &code);
  ASSERT_EQ(code, 0) << score;
  EXPECT_THAT(RmseRow(out, "model"), Not(HasSubstr("nan"))) << out;
  EXPECT_THAT(RmseRow(out, "fallback"), Not(HasSubstr("nan"))) << out;
  EXPECT_EQ(RmseRow(score, "model"), RmseRow(out, "model"));
  EXPECT_EQ(RmseRow(score, "fallback"), RmseRow(out, "fallback"));
  std::filesystem::remove_all(dir);
}

// Checked before the file is read or a server is called: usage errors (exit 2) naming the flag.
TEST(ReplayCli, BadFlagsAreUsageErrorsNamingTheFlag) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"replay", "--ngsim FILE or --sumo_fcd FILE is required"},
      {"replay --ngsim=x.csv --sumo_fcd=f.xml", "--ngsim and --sumo_fcd exclude each other"},
      {"replay --sumo_fcd=f.xml --sumo_lane_width=0",
       "--sumo_lane_width must be between 1 and 10 m, got 0"},
      {"replay --sumo_fcd=f.xml --sumo_median_y=nan", "--sumo_median_y must be finite"},
      {"replay --ngsim=x.csv --rate fast",
       "--rate 'fast' is not 1x, Nx (N from 0.001 to 1000000), max or lockstep"},
      {"replay --ngsim=x.csv --rate=0x", "--rate '0x' is not 1x, Nx"},
      {"replay --ngsim=x.csv --rate=1e-300x", "--rate '1e-300x' is not 1x, Nx"},
      {"replay --ngsim=x.csv --rate=infx", "--rate 'infx' is not 1x, Nx"},
      {"replay --ngsim=x.csv --rate=nanx", "--rate 'nanx' is not 1x, Nx"},
      {"replay --ngsim=x.csv --frames 9-3", "--frames '9-3' is not A-B with A <= B"},
      {"replay --ngsim=x.csv --frames=8", "--frames '8' is not A-B with A <= B"},
      {"replay --ngsim=x.csv --period=-2", "--period must be >= 0, got -2"},
      {"replay --ngsim=x.csv --period=two", "--period=two: "},
      {"replay --ngsim=x.csv --tls_key=k.pem", "mTLS needs both --tls_cert and --tls_key"},
      {"replay --ngsim=x.csv --timeout=5s", "--timeout is not a flag of `trajpred-client replay`"},
      {"replay --ngsim=x.csv --generate=5", "--generate is not a flag of `trajpred-client replay`"},
      {"replay --ngsim=x.csv more.csv", "takes no positional arguments, got 'more.csv'"},
      {"replay --ngsim=x.csv --progress=yes", "--progress 'yes' is not auto, on or off"},
      {"replay --ngsim=x.csv --wire=json", "--wire must be typed or packed, got 'json'"},
      {"replay --ngsim=x.csv --out=p.txt",
       "--out 'p.txt': the format follows the extension (.csv or .jsonl)"},
      {"replay --ngsim=x.csv --out=p.csv --out_format=parquet",
       "--out_format 'parquet' is not csv or jsonl"},
      {"replay --ngsim=x.csv --out_format=csv", "--out_format goes with --out FILE"},
      {"score --ngsim=x.csv", "--predictions FILE is required"},
      {"score --predictions=p.csv", "--ngsim FILE or --sumo_fcd FILE is required"},
      {"score --predictions=p.csv --ngsim=x.csv --period=-1", "--period must be >= 0, got -1"},
      {"score --predictions=p.csv --ngsim=x.csv --rate=1x",
       "--rate is not a flag of `trajpred-client score`"},
  };
  for (const auto& [args, message] : cases) {
    int code = -1;
    EXPECT_THAT(RunClient(args, &code), HasSubstr(message)) << args;
    EXPECT_EQ(code, 2) << args;
  }
}

TEST(ReplayCli, AnUnreadableFileOrAnEmptyRangeFailsNamingIt) {
  int code = -1;
  EXPECT_THAT(RunClient("replay --ngsim /nonexistent.csv", &code),
              HasSubstr("--ngsim: cannot open '/nonexistent.csv'"));
  EXPECT_EQ(code, 1);
  EXPECT_THAT(RunClient("replay --sumo_fcd /nonexistent.xml", &code),
              HasSubstr("--sumo_fcd: cannot open '/nonexistent.xml'"));
  EXPECT_EQ(code, 1);
  if (!std::filesystem::exists(kChunk)) GTEST_SKIP() << "the shared NGSIM chunk is absent";
  EXPECT_THAT(RunClient(std::string("replay --ngsim ") + kChunk + " --frames=900000-900010", &code),
              HasSubstr("--frames 900000-900010 selects no frame of the recording (frames "));
  EXPECT_EQ(code, 1);
  EXPECT_THAT(RunClient(std::string("replay --ngsim ") + kChunk + " --period=7", &code),
              HasSubstr("--period 7: the file holds 1 recording period(s)"));
  EXPECT_EQ(code, 1);
}

// Checked before the NGSIM file is read or a server is called.
TEST(ReplayCli, AnOutFileThatCannotBeWrittenFailsNamingTheFlag) {
  const std::string dir = MakeTempDir("replay_out");
  int code = -1;
  EXPECT_THAT(
      RunClient("replay --ngsim /nonexistent.csv --out " + dir + "/no/such/dir/p.csv", &code),
      HasSubstr("--out: cannot open '" + dir +
                "/no/such/dir/p.csv' for writing: No such file or directory"));
  EXPECT_EQ(code, 1);
  std::filesystem::create_directory(dir + "/d.csv");
  EXPECT_THAT(RunClient("replay --ngsim /nonexistent.csv --out " + dir + "/d.csv", &code),
              HasSubstr("--out: cannot open '" + dir + "/d.csv' for writing: Is a directory"));
  EXPECT_EQ(code, 1);
  std::filesystem::remove_all(dir);
}

// A predictions file that is not what replay writes: the error names the file, line and column
// (read before the NGSIM file).
TEST(ReplayCli, ScoreOfABadPredictionsFileNamesTheLineAndColumn) {
  const std::string dir = MakeTempDir("replay_score");
  std::string header = "frame,time_us,vehicle,model,version,fallback";
  for (int k = 1; k <= 10; ++k) header += ",x" + std::to_string(k) + ",y" + std::to_string(k);
  for (int s = 0; s < 9; ++s) header += ",neighbour" + std::to_string(s);
  header += ",slot_mask";
  std::string good = "8,800000,5,\"m,1\",abc,false";
  for (int c = 0; c < 20; ++c) good += ",1.5";
  for (int s = 0; s < 9; ++s) good += ",5";
  good += ",511";
  std::string bad_number = good;
  bad_number.replace(bad_number.find(",1.5,"), 5, ",1.5x,");
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"frame,vehicle\n1,2\n", "p line 1: the header is not frame,time_us,vehicle,"},
      {header + "\n" + good + "\n" + bad_number + "\n",
       "p line 3: column x1 '1.5x' is not a finite number"},
      {header + "\n" + good + "\n8,800000,5,m,abc,maybe\n", "p line 3: 6 fields, expected 36"},
      {header + "\n" + good + "\n" + good.substr(0, good.find(",false")) + ",no" +
           good.substr(good.find(",false") + 6) + "\n",
       "p line 3: column fallback 'no' is not true or false"},
      {header + "\n\"m\n", "p line 2: a quoted field is not closed"},
      {"{\"frame\": 8}\n", "p line 1: \"time_us\" is missing or not an integer"},
      {"{\"frame\": 8, \"time_us\": 1, \"vehicle\": 2, \"model\": \"m\", \"version\": \"v\", "
       "\"fallback\": false, \"future\": [[1, 2]], \"neighbours\": []}\n",
       "p line 1: \"future\" is missing or not 10 [x, y] points"},
      {"{\"frame\": 8,\n", "p line 1: not a JSON object"},
  };
  for (const auto& [text, message] : cases) {
    WriteFile(dir + "/p", text);
    int code = -1;
    const std::string out =
        RunClient("score --ngsim /nonexistent.csv --predictions " + dir + "/p", &code);
    EXPECT_THAT(out, HasSubstr("trajpred-client score: --predictions: " + dir + "/" + message))
        << text;
    EXPECT_EQ(code, 1) << text;
  }
  // A well-formed file goes on to the NGSIM file.
  WriteFile(dir + "/p", header + "\n" + good + "\n");
  int code = -1;
  EXPECT_THAT(RunClient("score --ngsim /nonexistent.csv --predictions " + dir + "/p", &code),
              HasSubstr("--ngsim: cannot open '/nonexistent.csv'"));
  EXPECT_EQ(code, 1);
  EXPECT_THAT(RunClient("replay --sumo_fcd /nonexistent.xml", &code),
              HasSubstr("--sumo_fcd: cannot open '/nonexistent.xml'"));
  EXPECT_EQ(code, 1);
  std::filesystem::remove_all(dir);
}

// A server draining mid-replay ends the stream UNAVAILABLE: with no reconnects allowed, replay
// says what was answered and which frames to replay against a serving server, and the server
// does not wait out its grace.
TEST(ReplayCli, ADrainingServerIsReportedAsReconnectWithTheFramesLeft) {
  if (!std::filesystem::exists(kChunk))
    GTEST_SKIP() << "the shared NGSIM chunk is absent: " << kChunk;
  const std::string dir = MakeTempDir("replay_drain");
  const std::string model_path = dir + "/m.safetensors";
  WriteFile(model_path, ModelBytes(Architecture::kCnnLstm, 3));
  ServerProcess server({"--model", "m=" + model_path, "--grace_period=60s"});
  std::thread stopper([&server] {
    std::this_thread::sleep_for(std::chrono::milliseconds(2500));
    server.Signal(SIGTERM);
  });
  int code = -1;
  const auto start = std::chrono::steady_clock::now();
  const std::string out =
      RunClient(std::string("replay --ngsim ") + kChunk +
                    " --frames 300-399 --rate 1x --reconnects 0 --target " + server.target(),
                &code);
  stopper.join();
  EXPECT_EQ(code, 1) << out;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(
      out, m,
      std::regex(R"(the server ended the stream after frame (\d+) \(UNAVAILABLE: the server is )"
                 R"(shutting down; reconnect.*\); reconnect and replay the rest with --frames )"
                 R"((\d+)-399)")))
      << out;
  EXPECT_EQ(std::stoi(m[2]), std::stoi(m[1]) + 1);
  EXPECT_GT(std::stoi(m[1]), 300);
  EXPECT_LT(std::stoi(m[1]), 399);
  EXPECT_EQ(server.Wait(30), 0) << server.Log();
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), 20)
      << "the drain waited for the grace period";
  EXPECT_THAT(server.Log(), HasSubstr("streams_ended_in_drain=1"));
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace trajpred::testing
