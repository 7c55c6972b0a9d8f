// trajpred-load: a load generator for trajpred-server (or any server of trajpred.v1).
// Closed loop (--concurrency callers, each waiting for its answer) or open loop (--rate calls/s
// on a fixed schedule, latency measured from the scheduled send time so that a slow server is
// not hidden by coordinated omission). Prints throughput, latency percentiles and errors.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "client/connection.h"
#include "client/generated_scenes.h"
#include "model/weights/model_file.h"
#include "proto/codec/scene_codec.h"
#include "trajpred/v1/trajpred.grpc.pb.h"

namespace trajpred::client {
namespace {

namespace v1 = trajpred::v1;
using Clock = std::chrono::steady_clock;

std::vector<FlagSpec> Flags() {
  std::vector<FlagSpec> flags = ConnectionFlags();
  flags.insert(
      flags.end(),
      {
          {"mode", "predict or batch", "predict"},
          {"batch", "scenes per BatchPredict call", "256"},
          {"concurrency", "closed loop: callers, each with one call in flight", "1"},
          {"rate", "open loop: calls per second on a fixed schedule (overrides --concurrency)",
           "0"},
          {"duration", "seconds to measure", "10"},
          {"warmup", "seconds of load before measuring", "1"},
          {"channels",
           "gRPC channels (connections) to spread callers over (default: min(callers, 4))", ""},
          {"model", "model name (default: the server's default)", ""},
          {"distinct", "distinct generated scenes to cycle through", "64"},
          {"seed", "random seed of the generated scenes", "1"},
          {"inprocess",
           "no server: run the same scenes and conversion through the model file "
           "given here, in this process, with the same closed-loop callers (the "
           "compute-only baseline the server's overhead is measured against)",
           ""},
          {"json", "print the result as one JSON object", "", false, true},
          {"help", "print this help", "", false, true},
      });
  return flags;
}

const char* CodeName(int code) {
  static constexpr const char* kNames[] = {"OK",
                                           "CANCELLED",
                                           "UNKNOWN",
                                           "INVALID_ARGUMENT",
                                           "DEADLINE_EXCEEDED",
                                           "NOT_FOUND",
                                           "ALREADY_EXISTS",
                                           "PERMISSION_DENIED",
                                           "RESOURCE_EXHAUSTED",
                                           "FAILED_PRECONDITION",
                                           "ABORTED",
                                           "OUT_OF_RANGE",
                                           "UNIMPLEMENTED",
                                           "INTERNAL",
                                           "UNAVAILABLE",
                                           "DATA_LOSS",
                                           "UNAUTHENTICATED"};
  return code >= 0 && code <= 16 ? kNames[code] : "UNKNOWN";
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

 private:
  mutable std::mutex mu_;
  std::map<int, int64_t> codes_;
  std::vector<int64_t> latencies_;
};

struct Plan {
  bool batch = false;
  int batch_size = 256;
  std::string model;
  std::vector<v1::PredictRequest> predicts;
  std::vector<v1::BatchPredictRequest> batches;
};

Plan MakePlan(bool batch, int batch_size, const std::string& model, int distinct, uint64_t seed) {
  Plan plan;
  plan.batch = batch;
  plan.batch_size = batch_size;
  std::mt19937_64 rng(seed);
  for (int i = 0; i < distinct; ++i) {
    if (batch) {
      v1::BatchPredictRequest r;
      r.set_model(model);
      for (int k = 0; k < batch_size; ++k) *r.add_scenes() = GenerateScene(rng);
      plan.batches.push_back(std::move(r));
    } else {
      v1::PredictRequest r;
      r.set_model(model);
      *r.mutable_scene() = GenerateScene(rng);
      plan.predicts.push_back(std::move(r));
    }
  }
  return plan;
}

int Run(int argc, char** argv) {
  absl::StatusOr<Args> args = Args::Parse(argc, argv, 1, Flags());
  if (!args.ok() || args->Has("help")) {
    if (!args.ok())
      std::fprintf(stderr, "trajpred-load: %s\n", std::string(args.status().message()).c_str());
    std::printf("usage: trajpred-load [flags]\n%s", Args::Usage(Flags()).c_str());
    return args.ok() ? 0 : 2;
  }
  absl::StatusOr<Connection> connection = Connection::FromArgs(*args);
  absl::StatusOr<int64_t> batch_size = args->GetInt("batch");
  absl::StatusOr<int64_t> concurrency = args->GetInt("concurrency");
  absl::StatusOr<double> rate = args->GetDouble("rate");
  absl::StatusOr<double> duration = args->GetDouble("duration");
  absl::StatusOr<double> warmup = args->GetDouble("warmup");
  absl::StatusOr<int64_t> distinct = args->GetInt("distinct");
  absl::StatusOr<int64_t> seed = args->GetInt("seed");
  for (const absl::Status& s :
       {connection.status(), batch_size.status(), concurrency.status(), rate.status(),
        duration.status(), warmup.status(), distinct.status(), seed.status()}) {
    if (!s.ok()) {
      std::fprintf(stderr, "trajpred-load: %s\n", std::string(s.message()).c_str());
      return 2;
    }
  }
  const std::string mode = args->Get("mode");
  if ((mode != "predict" && mode != "batch") || *batch_size < 1 || *concurrency < 1 || *rate < 0 ||
      *duration <= 0 || *warmup < 0 || *distinct < 1) {
    std::fprintf(stderr, "trajpred-load: a flag is out of range (see --help)\n");
    return 2;
  }
  const bool open_loop = *rate > 0;
  const int callers = open_loop ? 1 : static_cast<int>(*concurrency);
  int channels_n = std::min(callers, 4);
  if (args->Has("channels")) {
    absl::StatusOr<int64_t> c = args->GetInt("channels");
    if (!c.ok() || *c < 1) {
      std::fprintf(stderr, "trajpred-load: --channels needs a positive count\n");
      return 2;
    }
    channels_n = static_cast<int>(*c);
  }
  const Plan plan = MakePlan(mode == "batch", static_cast<int>(*batch_size), args->Get("model"),
                             static_cast<int>(*distinct), static_cast<uint64_t>(*seed));
  std::vector<std::unique_ptr<v1::TrajectoryPredictor::Stub>> stubs;
  for (int i = 0; i < channels_n; ++i)
    stubs.push_back(v1::TrajectoryPredictor::NewStub(connection->NewChannel()));

  Results results;
  const Clock::time_point start = Clock::now();
  const Clock::time_point measure_from =
      start + std::chrono::microseconds(static_cast<int64_t>(*warmup * 1e6));
  const Clock::time_point end =
      measure_from + std::chrono::microseconds(static_cast<int64_t>(*duration * 1e6));
  std::atomic<int64_t> skipped{0};

  if (args->Has("inprocess")) {
    absl::StatusOr<LoadedModel> model = LoadModelFile(args->Get("inprocess"));
    if (!model.ok()) {
      std::fprintf(stderr, "trajpred-load: %s\n", std::string(model.status().message()).c_str());
      return 2;
    }
    std::vector<std::thread> threads;
    for (int t = 0; t < callers; ++t) {
      threads.emplace_back([&, t] {
        std::vector<float> in, out;
        for (int64_t i = t;; i += callers) {
          const Clock::time_point sent = Clock::now();
          if (sent >= end) return;
          const int n = plan.batch ? plan.batch_size : 1;
          in.resize(static_cast<size_t>(n) * kSceneFloats);
          out.resize(static_cast<size_t>(n) * kFutureFloats);
          std::vector<api::EgoOrigin> origins(n);
          v1::BatchPredictResponse response;
          for (int k = 0; k < n; ++k) {
            const v1::Scene& scene = plan.batch ? plan.batches[i % plan.batches.size()].scenes(k)
                                                : plan.predicts[i % plan.predicts.size()].scene();
            (void)api::EncodeScene(scene, "scene", in.data() + k * kSceneFloats, &origins[k]);
          }
          const absl::Status s = model->predictor->Predict(in, absl::MakeSpan(out));
          for (int k = 0; k < n; ++k) {
            api::DecodeFuture(out.data() + k * kFutureFloats, origins[k],
                                 response.add_results()->mutable_trajectory());
          }
          const Clock::time_point done = Clock::now();
          results.Add(s.ok() ? 0 : 13, (done - sent).count(), sent >= measure_from && done <= end);
        }
      });
    }
    for (std::thread& t : threads) t.join();
  } else if (!open_loop) {
    std::vector<std::thread> threads;
    for (int t = 0; t < callers; ++t) {
      threads.emplace_back([&, t] {
        v1::TrajectoryPredictor::Stub& stub = *stubs[t % stubs.size()];
        for (int64_t i = t;; i += callers) {
          const Clock::time_point sent = Clock::now();
          if (sent >= end) return;
          grpc::ClientContext ctx;
          connection->Prepare(&ctx);
          grpc::Status status;
          if (plan.batch) {
            v1::BatchPredictResponse response;
            status = stub.BatchPredict(&ctx, plan.batches[i % plan.batches.size()], &response);
          } else {
            v1::PredictResponse response;
            status = stub.Predict(&ctx, plan.predicts[i % plan.predicts.size()], &response);
          }
          const Clock::time_point done = Clock::now();
          results.Add(status.error_code(), (done - sent).count(),
                      sent >= measure_from && done <= end);
        }
      });
    }
    for (std::thread& t : threads) t.join();
  } else {
    // One scheduler; answers arrive on gRPC's threads. At most kMaxOutstanding calls in flight:
    // beyond that the client itself is the bottleneck, and those sends are counted as skipped.
    constexpr int64_t kMaxOutstanding = 8192;
    std::atomic<int64_t> outstanding{0};
    const auto period = std::chrono::nanoseconds(static_cast<int64_t>(1e9 / *rate));
    Clock::time_point next = start;
    for (int64_t i = 0; next < end; ++i, next += period) {
      std::this_thread::sleep_until(next);
      if (outstanding.load() >= kMaxOutstanding) {
        if (next >= measure_from) skipped++;
        continue;
      }
      outstanding++;
      const Clock::time_point scheduled = next;
      auto ctx = std::make_shared<grpc::ClientContext>();
      connection->Prepare(ctx.get());
      v1::TrajectoryPredictor::Stub& stub = *stubs[i % stubs.size()];
      auto finish = [&, scheduled, ctx](const grpc::Status& status) {
        const Clock::time_point done = Clock::now();
        results.Add(status.error_code(), (done - scheduled).count(),
                    scheduled >= measure_from && done <= end);
        outstanding--;
      };
      if (plan.batch) {
        auto response = std::make_shared<v1::BatchPredictResponse>();
        stub.async()->BatchPredict(ctx.get(), &plan.batches[i % plan.batches.size()],
                                   response.get(),
                                   [finish, response](grpc::Status s) { finish(s); });
      } else {
        auto response = std::make_shared<v1::PredictResponse>();
        stub.async()->Predict(ctx.get(), &plan.predicts[i % plan.predicts.size()], response.get(),
                              [finish, response](grpc::Status s) { finish(s); });
      }
    }
    while (outstanding.load() > 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }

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
  const int scenes_per_call = plan.batch ? plan.batch_size : 1;
  const double calls_per_s = ok / *duration;
  nlohmann::ordered_json j;
  j["target"] = args->Has("inprocess") ? "inprocess" : args->Get("target");
  j["mode"] = mode;
  if (plan.batch) j["batch"] = plan.batch_size;
  if (open_loop)
    j["rate"] = *rate;
  else
    j["concurrency"] = callers;
  j["duration_s"] = *duration;
  j["calls"] = calls;
  j["ok"] = ok;
  j["calls_per_s"] = calls_per_s;
  j["scenes_per_s"] = calls_per_s * scenes_per_call;
  j["latency_us"] = {{"p50", pct(50)},
                     {"p90", pct(90)},
                     {"p99", pct(99)},
                     {"p99.9", pct(99.9)},
                     {"max", lat.empty() ? 0.0 : lat.back() / 1e3}};
  nlohmann::ordered_json errors = nlohmann::ordered_json::object();
  for (const auto& [c, n] : codes) {
    if (c != 0) errors[CodeName(c)] = n;
  }
  j["errors"] = errors;
  if (open_loop) j["skipped_client_saturated"] = skipped.load();
  if (args->Has("json")) {
    std::printf("%s\n", j.dump().c_str());
  } else {
    std::printf("%s %s%s, %s, %.1f s measured\n",
                args->Has("inprocess") ? "in-process" : args->Get("target").c_str(), mode.c_str(),
                plan.batch ? absl::StrCat("(", plan.batch_size, ")").c_str() : "",
                open_loop ? absl::StrCat("open loop at ", *rate, " calls/s").c_str()
                          : absl::StrCat("closed loop, concurrency ", callers).c_str(),
                *duration);
    std::printf("calls %lld, ok %lld: %.1f calls/s, %.1f scenes/s\n", static_cast<long long>(calls),
                static_cast<long long>(ok), calls_per_s, calls_per_s * scenes_per_call);
    std::printf("latency µs: p50 %.1f  p90 %.1f  p99 %.1f  p99.9 %.1f  max %.1f\n", pct(50),
                pct(90), pct(99), pct(99.9), lat.empty() ? 0.0 : lat.back() / 1e3);
    for (const auto& [c, n] : codes) {
      if (c != 0) std::printf("errors %s: %lld\n", CodeName(c), static_cast<long long>(n));
    }
    if (open_loop && skipped.load() > 0) {
      std::printf("skipped (client saturated): %lld\n", static_cast<long long>(skipped.load()));
    }
  }
  return ok > 0 ? 0 : 1;
}

}  // namespace
}  // namespace trajpred::client

int main(int argc, char** argv) { return trajpred::client::Run(argc, argv); }
