// trajpred-load: a load generator for trajpred-server (or any server of trajpred.v1).
// Closed loop (--concurrency callers, each waiting for its answer) or open loop (--rate calls/s
// on a fixed schedule, latency measured from the scheduled send time so that a slow server is
// not hidden by coordinated omission). Prints throughput, latency percentiles and errors.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <functional>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "client/connection.h"
#include "client/generated_scenes.h"
#include "model/weights/model_file.h"
#include "proto/codec/scene_codec.h"
#include "trajpred/v1/trajpred.grpc.pb.h"
#include "util/flags.h"

ABSL_FLAG(std::string, mode, "predict", "predict (Predict calls) or batch (BatchPredict calls)");
ABSL_FLAG(int32_t, batch, 256, "scenes per BatchPredict call (1 to 65536)");
ABSL_FLAG(int32_t, concurrency, 1,
          "closed loop: callers (1 to 4096), each with one call in flight");
ABSL_FLAG(double, rate, 0,
          "open loop: calls per second on a fixed schedule, 0.01 to 1000000 (0: closed loop)");
ABSL_FLAG(absl::Duration, duration, absl::Seconds(10), "how long to measure, e.g. 10s");
ABSL_FLAG(absl::Duration, warmup, absl::Seconds(1), "load before measuring, e.g. 1s or 0s");
ABSL_FLAG(std::optional<int32_t>, channels, std::nullopt,
          "gRPC channels (connections) to spread callers over, 1 to 1024 (default: min(callers, "
          "4))");
ABSL_FLAG(std::string, model, "", "model name (default: the server's default)");
ABSL_FLAG(int32_t, distinct, 64,
          "distinct generated scenes (or batches) to cycle through (1 to 65536)");
ABSL_FLAG(int32_t, seed, 1, "random seed of the generated scenes");
ABSL_FLAG(std::string, inprocess, "",
          "no server: the same scenes, conversion and closed-loop callers through this model "
          "file in this process (the baseline of the server's overhead)");
ABSL_FLAG(std::string, wire, "typed",
          "typed (Scene and Trajectory messages) or packed (PackedScenes in, PackedTrajectories "
          "out: one float64 byte string each way)");
ABSL_FLAG(bool, json, false, "print the result as one JSON object");

namespace trajpred::client {
namespace {

namespace v1 = trajpred::v1;
using Clock = std::chrono::steady_clock;

constexpr char kProgram[] = "trajpred-load";
// Every generated scene is held in memory for the whole run (about 8 kB each as messages).
constexpr int64_t kMaxScenes = 65536;

// The command line, checked.
struct Options {
  bool batch = false;
  int batch_size = 1;
  int callers = 1;
  double rate = 0;  // calls/s; 0: closed loop
  absl::Duration duration;
  absl::Duration warmup;
  int channels = 1;
  std::string model;
  int distinct = 1;
  uint64_t seed = 1;
  std::string inprocess;  // model file; empty: a server
  bool packed = false;
  bool json = false;
};

absl::Status OutOfRange(absl::string_view flag, absl::string_view range, absl::string_view got) {
  return absl::InvalidArgumentError(absl::StrCat("--", flag, " must be ", range, ", got ", got));
}

absl::Status CheckCount(absl::string_view flag, int32_t value, int32_t max) {
  if (value >= 1 && value <= max) return absl::OkStatus();
  return OutOfRange(flag, absl::StrCat("between 1 and ", max), absl::StrCat(value));
}

absl::Status CheckDuration(absl::string_view flag, absl::Duration value, bool zero_ok) {
  if ((zero_ok ? value >= absl::ZeroDuration() : value > absl::ZeroDuration()) &&
      value <= absl::Hours(24)) {
    return absl::OkStatus();
  }
  return OutOfRange(flag, zero_ok ? "between 0s and 24h" : "positive and at most 24h",
                    absl::FormatDuration(value));
}

// The flags as Options; the error names the flag.
absl::StatusOr<Options> OptionsFromFlags() {
  Options o;
  const std::string mode = absl::GetFlag(FLAGS_mode);
  if (mode != "predict" && mode != "batch") {
    return OutOfRange("mode", "predict or batch", absl::StrCat("'", mode, "'"));
  }
  o.batch = mode == "batch";
  const int32_t batch = absl::GetFlag(FLAGS_batch);
  const int32_t concurrency = absl::GetFlag(FLAGS_concurrency);
  const int32_t distinct = absl::GetFlag(FLAGS_distinct);
  for (absl::Status s :
       {CheckCount("batch", batch, kMaxScenes), CheckCount("concurrency", concurrency, 4096),
        CheckCount("distinct", distinct, kMaxScenes)}) {
    if (!s.ok()) return s;
  }
  o.batch_size = o.batch ? batch : 1;
  o.distinct = distinct;
  if (static_cast<int64_t>(o.distinct) * o.batch_size > kMaxScenes) {
    return absl::InvalidArgumentError(absl::StrCat(
        "--distinct=", o.distinct, " batches of --batch=", o.batch_size, " scenes are ",
        static_cast<int64_t>(o.distinct) * o.batch_size, " scenes; at most ", kMaxScenes));
  }
  o.rate = absl::GetFlag(FLAGS_rate);
  // Bounded so that the send period (1 s / rate) is a representable time.
  if (!(o.rate == 0 || (o.rate >= 0.01 && o.rate <= 1e6))) {
    return OutOfRange("rate", "0 (closed loop) or from 0.01 to 1000000 calls/s",
                      absl::StrCat(o.rate));
  }
  o.callers = o.rate > 0 ? 1 : concurrency;
  o.duration = absl::GetFlag(FLAGS_duration);
  o.warmup = absl::GetFlag(FLAGS_warmup);
  for (absl::Status s :
       {CheckDuration("duration", o.duration, false), CheckDuration("warmup", o.warmup, true)}) {
    if (!s.ok()) return s;
  }
  o.channels = std::min(o.callers, 4);
  if (const std::optional<int32_t> channels = absl::GetFlag(FLAGS_channels)) {
    if (absl::Status s = CheckCount("channels", *channels, 1024); !s.ok()) return s;
    o.channels = *channels;
  }
  o.model = absl::GetFlag(FLAGS_model);
  o.seed = static_cast<uint64_t>(absl::GetFlag(FLAGS_seed));
  o.inprocess = absl::GetFlag(FLAGS_inprocess);
  if (!o.inprocess.empty() && o.rate > 0) {
    return absl::InvalidArgumentError("--inprocess runs closed loop only: it takes no --rate");
  }
  const std::string wire = absl::GetFlag(FLAGS_wire);
  if (wire != "typed" && wire != "packed") {
    return OutOfRange("wire", "typed or packed", absl::StrCat("'", wire, "'"));
  }
  o.packed = wire == "packed";
  o.json = absl::GetFlag(FLAGS_json);
  return o;
}

// Latencies and outcomes of the measured window; shared by every caller.
class Results {
 public:
  void Add(int code, int64_t latency_ns, bool measured) {
    if (!measured) return;
    std::lock_guard<std::mutex> lock(mu_);
    codes_[code]++;
    if (code == 0) latencies_.push_back(latency_ns);
  }
  std::map<int, int64_t> codes() const {
    std::lock_guard<std::mutex> lock(mu_);
    return codes_;
  }
  std::vector<int64_t> latencies() const {
    std::lock_guard<std::mutex> lock(mu_);
    return latencies_;
  }
  // Keeps the first non-empty Connection::Hint of a failed call, to print when none succeeded.
  void NoteHint(const std::string& hint) {
    if (hint.empty()) return;
    std::lock_guard<std::mutex> lock(mu_);
    if (hint_.empty()) hint_ = hint;
  }
  std::string hint() const {
    std::lock_guard<std::mutex> lock(mu_);
    return hint_;
  }

 private:
  mutable std::mutex mu_;
  std::map<int, int64_t> codes_;
  std::vector<int64_t> latencies_;
  std::string hint_;
};

struct Plan {
  bool batch = false;
  bool packed = false;
  int batch_size = 1;
  std::vector<v1::PredictRequest> predicts;
  std::vector<v1::BatchPredictRequest> batches;
};

Plan MakePlan(const Options& o) {
  Plan plan;
  plan.batch = o.batch;
  plan.batch_size = o.batch_size;
  plan.packed = o.packed;
  std::mt19937_64 rng(o.seed);
  // The packed form holds the very same doubles, so both forms load the server alike.
  auto pack = [&rng](int n, v1::PackedScenes* packed) {
    packed->set_count(n);
    packed->mutable_xy()->reserve(static_cast<size_t>(n) * api::kPackedSceneBytes);
    for (int k = 0; k < n; ++k)
      (void)api::AppendPackedScene(GenerateScene(rng), packed->mutable_xy());
  };
  for (int i = 0; i < o.distinct; ++i) {
    if (o.batch) {
      v1::BatchPredictRequest r;
      r.set_model(o.model);
      if (o.packed) {
        pack(o.batch_size, r.mutable_packed_scenes());
        r.set_packed_response(true);
      } else {
        for (int k = 0; k < o.batch_size; ++k) *r.add_scenes() = GenerateScene(rng);
      }
      plan.batches.push_back(std::move(r));
    } else {
      v1::PredictRequest r;
      r.set_model(o.model);
      if (o.packed) {
        pack(1, r.mutable_packed_scene());
        r.set_packed_response(true);
      } else {
        *r.mutable_scene() = GenerateScene(rng);
      }
      plan.predicts.push_back(std::move(r));
    }
  }
  return plan;
}

// The measured window: calls sent from measure_from and answered by end count.
struct Window {
  Clock::time_point start;
  Clock::time_point measure_from;
  Clock::time_point end;
  bool Measured(Clock::time_point sent, Clock::time_point done) const {
    return sent >= measure_from && done <= end;
  }
};

Window MakeWindow(const Options& o) {
  Window w;
  w.start = Clock::now();
  w.measure_from = w.start + absl::ToChronoNanoseconds(o.warmup);
  w.end = w.measure_from + absl::ToChronoNanoseconds(o.duration);
  return w;
}

// This process's CPU time (every thread, user and system) from a window's measure_from to its
// end, read by a thread of its own that sleeps meanwhile: the client's own cost beside the
// answers it measured, so that a client sharing the server's cores is seen, not hidden.
class ProcessCpu {
 public:
  explicit ProcessCpu(const Window& window)
      : thread_([this, window] {
          std::this_thread::sleep_until(window.measure_from);
          const double from = Now();
          std::this_thread::sleep_until(window.end);
          seconds_ = Now() - from;
        }) {}
  // Waits for the window's end.
  double Seconds() {
    if (thread_.joinable()) thread_.join();
    return seconds_;
  }

 private:
  static double Now() {
    timespec t{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return static_cast<double>(t.tv_sec) + t.tv_nsec * 1e-9;
  }
  double seconds_ = 0;
  std::thread thread_;
};

// Closed loop: `callers` threads, each making call(thread, i) for its i = thread, thread +
// callers, … until the window ends; call returns the status code.
void RunCallers(int callers, const Window& window,
                const std::function<int(int thread, int64_t i)>& call, Results* results) {
  std::vector<std::thread> threads;
  for (int t = 0; t < callers; ++t) {
    threads.emplace_back([&, t] {
      for (int64_t i = t;; i += callers) {
        const Clock::time_point sent = Clock::now();
        if (sent >= window.end) return;
        const int code = call(t, i);
        const Clock::time_point done = Clock::now();
        results->Add(code, (done - sent).count(), window.Measured(sent, done));
      }
    });
  }
  for (std::thread& t : threads) t.join();
}

// The server's work without the server: decode, predict and encode in this process, in the
// wire form of --wire.
int PredictInProcess(const Plan& plan, const Predictor& predictor, int64_t i) {
  thread_local std::vector<float> in;
  thread_local std::vector<float> out;
  const int n = plan.batch_size;
  in.resize(static_cast<size_t>(n) * kSceneFloats);
  out.resize(static_cast<size_t>(n) * kFutureFloats);
  std::vector<api::EgoOrigin> origins(n);
  const v1::BatchPredictRequest* batch =
      plan.batch ? &plan.batches[i % plan.batches.size()] : nullptr;
  const v1::PredictRequest* one = plan.batch ? nullptr : &plan.predicts[i % plan.predicts.size()];
  for (int k = 0; k < n; ++k) {
    float* scene_in = in.data() + k * kSceneFloats;
    if (plan.packed) {
      const std::string& xy = batch ? batch->packed_scenes().xy() : one->packed_scene().xy();
      (void)api::EncodePackedScene(xy.data() + k * api::kPackedSceneBytes, "scene", scene_in,
                                   &origins[k]);
    } else {
      (void)api::EncodeScene(batch ? batch->scenes(k) : one->scene(), "scene", scene_in,
                             &origins[k]);
    }
  }
  const absl::Status s = predictor.Predict(in, absl::MakeSpan(out));
  v1::BatchPredictResponse response;
  if (plan.packed) {
    std::string* xy = response.mutable_packed_trajectories()->mutable_xy();
    xy->resize(static_cast<size_t>(n) * api::kPackedFutureBytes);
    for (int k = 0; k < n; ++k) {
      api::DecodePackedFuture(out.data() + k * kFutureFloats, origins[k],
                              xy->data() + k * api::kPackedFutureBytes);
    }
  } else {
    for (int k = 0; k < n; ++k) {
      api::DecodeFuture(out.data() + k * kFutureFloats, origins[k],
                        response.add_results()->mutable_trajectory());
    }
  }
  return static_cast<int>(s.code());
}

using Stubs = std::vector<std::unique_ptr<v1::TrajectoryPredictor::Stub>>;

int CallServer(const Plan& plan, const Connection& connection, v1::TrajectoryPredictor::Stub& stub,
               int64_t i, Results* results) {
  grpc::ClientContext ctx;
  connection.Prepare(&ctx);
  grpc::Status status;
  if (plan.batch) {
    v1::BatchPredictResponse response;
    status = stub.BatchPredict(&ctx, plan.batches[i % plan.batches.size()], &response);
  } else {
    v1::PredictResponse response;
    status = stub.Predict(&ctx, plan.predicts[i % plan.predicts.size()], &response);
  }
  if (!status.ok()) results->NoteHint(connection.Hint(status));
  return status.error_code();
}

// Open loop: one scheduler sending at `rate`; answers arrive on gRPC's threads and latency
// counts from the scheduled send. At most kMaxOutstanding calls are in flight: beyond that the
// client itself is the bottleneck, and those sends are counted as skipped (the result).
int64_t RunOpenLoop(double rate, const Plan& plan, const Connection& connection, const Stubs& stubs,
                    const Window& window, Results* results) {
  constexpr int64_t kMaxOutstanding = 8192;
  std::atomic<int64_t> outstanding{0};
  int64_t skipped = 0;
  const auto period = std::chrono::nanoseconds(static_cast<int64_t>(1e9 / rate));
  Clock::time_point next = window.start;
  for (int64_t i = 0; next < window.end; ++i, next += period) {
    std::this_thread::sleep_until(next);
    if (outstanding.load() >= kMaxOutstanding) {
      if (next >= window.measure_from) skipped++;
      continue;
    }
    outstanding++;
    const Clock::time_point scheduled = next;
    auto ctx = std::make_shared<grpc::ClientContext>();
    connection.Prepare(ctx.get());
    v1::TrajectoryPredictor::Stub& stub = *stubs[i % stubs.size()];
    auto finish = [&, scheduled, ctx](const grpc::Status& status) {
      const Clock::time_point done = Clock::now();
      results->Add(status.error_code(), (done - scheduled).count(),
                   window.Measured(scheduled, done));
      if (!status.ok()) results->NoteHint(connection.Hint(status));
      outstanding--;
    };
    if (plan.batch) {
      auto response = std::make_shared<v1::BatchPredictResponse>();
      stub.async()->BatchPredict(ctx.get(), &plan.batches[i % plan.batches.size()], response.get(),
                                 [finish, response](grpc::Status s) { finish(s); });
    } else {
      auto response = std::make_shared<v1::PredictResponse>();
      stub.async()->Predict(ctx.get(), &plan.predicts[i % plan.predicts.size()], response.get(),
                            [finish, response](grpc::Status s) { finish(s); });
    }
  }
  while (outstanding.load() > 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  return skipped;
}

// Prints the results (one JSON object with --json); the exit code: 0 if any call succeeded.
int Report(const Options& o, const std::string& target, const Results& results, int64_t skipped,
           double cpu_s) {
  std::vector<int64_t> lat = results.latencies();
  std::sort(lat.begin(), lat.end());
  auto pct = [&](double p) -> double {
    if (lat.empty()) return 0;
    const size_t k = std::min(lat.size() - 1, static_cast<size_t>(p / 100.0 * lat.size()));
    return lat[k] / 1e3;
  };
  const std::map<int, int64_t> codes = results.codes();
  int64_t calls = 0;
  for (const auto& [c, n] : codes) calls += n;
  const int64_t ok = codes.count(0) ? codes.at(0) : 0;
  const bool open_loop = o.rate > 0;
  const double duration_s = absl::ToDoubleSeconds(o.duration);
  const double calls_per_s = ok / duration_s;
  const std::string mode = o.batch ? "batch" : "predict";
  nlohmann::ordered_json j;
  j["target"] = target;
  j["mode"] = mode;
  j["wire"] = o.packed ? "packed" : "typed";
  if (o.batch) j["batch"] = o.batch_size;
  if (open_loop) {
    j["rate"] = o.rate;
  } else {
    j["concurrency"] = o.callers;
  }
  j["duration_s"] = duration_s;
  j["calls"] = calls;
  j["ok"] = ok;
  j["calls_per_s"] = calls_per_s;
  j["scenes_per_s"] = calls_per_s * o.batch_size;
  // Over the measured window: the calls that ended after it add a little CPU and no answers.
  j["client_cpu_s"] = cpu_s;
  j["client_cpu_us_per_scene"] =
      ok > 0 ? 1e6 * cpu_s / (static_cast<double>(ok) * o.batch_size) : 0.0;
  j["latency_us"] = {{"p50", pct(50)},
                     {"p90", pct(90)},
                     {"p99", pct(99)},
                     {"p99.9", pct(99.9)},
                     {"max", lat.empty() ? 0.0 : lat.back() / 1e3}};
  nlohmann::ordered_json errors = nlohmann::ordered_json::object();
  for (const auto& [c, n] : codes) {
    if (c != 0) errors[StatusCodeName(c)] = n;
  }
  j["errors"] = errors;
  if (open_loop) j["skipped_client_saturated"] = skipped;
  // On stderr, so that --json's output stays one object.
  if (const std::string hint = results.hint(); ok == 0 && !hint.empty()) {
    std::fprintf(stderr, "%s: no call succeeded; %s\n", kProgram, hint.c_str());
  }
  if (o.json) {
    std::printf("%s\n", j.dump().c_str());
    return ok > 0 ? 0 : 1;
  }
  std::printf("%s %s%s %s, %s, %.1f s measured\n",
              o.inprocess.empty() ? target.c_str() : "in-process", mode.c_str(),
              o.batch ? absl::StrCat("(", o.batch_size, ")").c_str() : "",
              o.packed ? "packed" : "typed",
              open_loop ? absl::StrCat("open loop at ", o.rate, " calls/s").c_str()
                        : absl::StrCat("closed loop, concurrency ", o.callers).c_str(),
              duration_s);
  std::printf("calls %lld, ok %lld: %.1f calls/s, %.1f scenes/s\n", static_cast<long long>(calls),
              static_cast<long long>(ok), calls_per_s, calls_per_s * o.batch_size);
  std::printf("latency µs: p50 %.1f  p90 %.1f  p99 %.1f  p99.9 %.1f  max %.1f\n", pct(50), pct(90),
              pct(99), pct(99.9), lat.empty() ? 0.0 : lat.back() / 1e3);
  std::printf("this client's CPU: %.2f s over the window, %.1f µs a scene answered\n", cpu_s,
              j["client_cpu_us_per_scene"].get<double>());
  for (const auto& [c, n] : codes) {
    if (c != 0) {
      std::printf("errors %s: %lld\n", StatusCodeName(c).c_str(), static_cast<long long>(n));
    }
  }
  if (open_loop && skipped > 0) {
    std::printf("skipped (client saturated): %lld\n", static_cast<long long>(skipped));
  }
  return ok > 0 ? 0 : 1;
}

int Run(int argc, char** argv) {
  // Debian's Abseil is built with its debug checks, so every Mutex lock (gRPC's too) records
  // lock-order edges in a global graph for deadlock detection: 5x the cost of a lock
  // (bench/mutex_bench).
  absl::SetMutexDeadlockDetectionMode(absl::OnDeadlockCycle::kIgnore);
  const std::vector<std::string> positionals = ParseFlagsOrExit(
      argc, argv, kProgram,
      "usage: trajpred-load [flags]\n"
      "Loads a trajpred-server with generated scenes and prints throughput, latency percentiles\n"
      "and errors by code: closed loop (--concurrency callers) or open loop (--rate calls/s).\n"
      "--inprocess MODEL_FILE measures the model alone, without a server.");
  if (!positionals.empty()) {
    return UsageError(
        kProgram, absl::StrCat("takes no positional arguments, got '", positionals.front(), "'"));
  }
  const absl::StatusOr<Options> options = OptionsFromFlags();
  if (!options.ok()) return UsageError(kProgram, options.status().message());
  const Options& o = *options;
  const Plan plan = MakePlan(o);
  Results results;
  int64_t skipped = 0;
  if (!o.inprocess.empty()) {
    const absl::StatusOr<LoadedModel> model = LoadModelFile(o.inprocess);
    if (!model.ok())
      return UsageError(kProgram, absl::StrCat("--inprocess: ", model.status().message()));
    const Predictor& predictor = *model->predictor;
    const Window window = MakeWindow(o);
    ProcessCpu cpu(window);
    RunCallers(
        o.callers, window, [&](int, int64_t i) { return PredictInProcess(plan, predictor, i); },
        &results);
    return Report(o, "inprocess", results, skipped, cpu.Seconds());
  }
  const absl::StatusOr<Connection> connection = Connection::FromFlags();
  if (!connection.ok()) return UsageError(kProgram, connection.status().message());
  Stubs stubs;
  for (int i = 0; i < o.channels; ++i) {
    stubs.push_back(v1::TrajectoryPredictor::NewStub(connection->NewChannel()));
  }
  const Window window = MakeWindow(o);
  ProcessCpu cpu(window);
  if (o.rate > 0) {
    skipped = RunOpenLoop(o.rate, plan, *connection, stubs, window, &results);
  } else {
    RunCallers(
        o.callers, window,
        [&](int t, int64_t i) {
          return CallServer(plan, *connection, *stubs[t % stubs.size()], i, &results);
        },
        &results);
  }
  return Report(o, connection->target(), results, skipped, cpu.Seconds());
}

}  // namespace
}  // namespace trajpred::client

int main(int argc, char** argv) { return trajpred::client::Run(argc, argv); }
