// trajpred-client: one-off calls to a trajpred-server.
//   trajpred-client predict --scene examples/scene.json
//   trajpred-client batch --scenes FILE.json | --generate N
//   trajpred-client info [--model NAME] | list | health [--service NAME]
//   trajpred-client example-scene [--seed S]   (prints a plausible scene JSON in metres)
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/time/time.h"
#include "client/connection.h"
#include "client/generated_scenes.h"
#ifdef TRAJPRED_CLIENT_WITH_NGSIM
#include "client/ngsim_scene.h"
#endif
#include "client/scene_json.h"
#include "google/protobuf/util/json_util.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "trajpred/v1/trajpred.grpc.pb.h"

namespace trajpred::client {
namespace {

namespace v1 = trajpred::v1;

std::vector<FlagSpec> Flags() {
  std::vector<FlagSpec> flags = ConnectionFlags();
  flags.insert(
      flags.end(),
      {
          {"model", "model name on the server (default: the server's default)", ""},
          {"scene", "predict: JSON scene in metres ({\"tracks\": [[[x,y]×16]×9]})", ""},
          {"ngsim",
           "predict: build the scene from this NGSIM file (any of its shapes, gzip too) "
           "with --vehicle and --frame, and print the recorded future beside the prediction",
           ""},
          {"vehicle", "predict --ngsim: the ego's Vehicle_ID", ""},
          {"frame", "predict --ngsim: the current Frame_ID t", ""},
          {"period", "predict --ngsim: recording period index in a combined file (default: first)",
           "-1"},
          {"scenes", "batch: JSON {\"scenes\": [scene, …]}", ""},
          {"generate", "batch: send this many generated scenes instead of --scenes", ""},
          {"seed", "example-scene / --generate: random seed", "1"},
          {"service", "health: the service to ask about (\"\" = the whole server)", ""},
          {"json", "print the response as JSON", "", false, true},
          {"help", "print this help", "", false, true},
      });
  return flags;
}

int Usage(FILE* out) {
  std::fprintf(out,
               "usage: trajpred-client COMMAND [flags]\n"
               "commands: predict, batch, info, list, health, example-scene\n"
               "Coordinates are metres in any fixed road frame (x lateral, y along the road);\n"
               "see docs/API.md.\n%s",
               Args::Usage(Flags()).c_str());
  return out == stdout ? 0 : 2;
}

void PrintModel(const v1::ModelRef& m) {
  std::printf("model %s (%s) version %s\n", m.name().c_str(), m.architecture().c_str(),
              m.version().c_str());
}

void PrintTrajectory(const v1::Trajectory& t) {
  std::printf("  %6s %12s %12s\n", "t (s)", "x (m)", "y (m)");
  for (int i = 0; i < t.points_size(); ++i) {
    std::printf("  %6.1f %12.3f %12.3f\n", 0.5 * (i + 1), t.points(i).x(), t.points(i).y());
  }
}

void PrintInfo(const v1::ModelInfo& m) {
  std::printf("%s%s: %s\n", m.name().c_str(), m.is_default() ? " (default)" : "",
              m.loaded() ? "loaded" : "NOT LOADED");
  std::printf("  architecture %s\n  version %s\n  source %s\n", m.architecture().c_str(),
              m.version().c_str(), m.source_path().c_str());
  if (m.loaded()) {
    std::printf(
        "  loaded at %s\n",
        absl::FormatTime(absl::FromUnixMillis(m.loaded_at_unix_ms()), absl::UTCTimeZone()).c_str());
  }
  std::printf("  reloads %lld, refused %lld\n", static_cast<long long>(m.reloads()),
              static_cast<long long>(m.reload_failures()));
  if (!m.last_reload_error().empty()) {
    std::printf(
        "  last refusal (%s): %s\n",
        absl::FormatTime(absl::FromUnixMillis(m.last_reload_error_unix_ms()), absl::UTCTimeZone())
            .c_str(),
        m.last_reload_error().c_str());
  }
  for (const auto& [k, v] : m.metadata()) std::printf("  metadata %s = %s\n", k.c_str(), v.c_str());
}

int Fail(const std::string& what) {
  std::fprintf(stderr, "trajpred-client: %s\n", what.c_str());
  return 1;
}

int Run(int argc, char** argv) {
  if (argc < 2) return Usage(stderr);
  const std::string command = argv[1];
  if (command == "--help" || command == "help") return Usage(stdout);
  absl::StatusOr<Args> args = Args::Parse(argc, argv, 2, Flags());
  if (!args.ok()) {
    std::fprintf(stderr, "trajpred-client: %s\n", std::string(args.status().message()).c_str());
    return Usage(stderr);
  }
  if (args->Has("help")) return Usage(stdout);
  absl::StatusOr<int64_t> seed = args->GetInt("seed");
  if (!seed.ok()) return Fail(std::string(seed.status().message()));
  if (command == "example-scene") {
    std::mt19937_64 rng(*seed);
    std::printf("%s", SceneToJson(GenerateScene(rng)).c_str());
    return 0;
  }
  absl::StatusOr<Connection> connection = Connection::FromArgs(*args);
  if (!connection.ok()) return Fail(std::string(connection.status().message()));
  std::shared_ptr<grpc::Channel> channel = connection->NewChannel();
  auto stub = v1::TrajectoryPredictor::NewStub(channel);
  const bool json = args->Has("json");

  if (command == "predict") {
    v1::PredictRequest request;
    request.set_model(args->Get("model"));
    std::optional<v1::Trajectory> truth;
    if (args->Has("ngsim")) {
#ifdef TRAJPRED_CLIENT_WITH_NGSIM
      absl::StatusOr<int64_t> vehicle = args->GetInt("vehicle");
      absl::StatusOr<int64_t> frame = args->GetInt("frame");
      absl::StatusOr<int64_t> period = args->GetInt("period");
      if (!vehicle.ok() || !frame.ok() || !period.ok()) {
        return Fail("predict --ngsim needs --vehicle ID and --frame F (integers)");
      }
      absl::StatusOr<NgsimScene> piece =
          SceneFromNgsim(args->Get("ngsim"), static_cast<int32_t>(*vehicle),
                         static_cast<int32_t>(*frame), static_cast<int>(*period));
      if (!piece.ok()) return Fail(std::string(piece.status().message()));
      *request.mutable_scene() = piece->scene;
      truth = piece->truth;
      if (!json) {
        std::string ids;
        for (int32_t id : piece->vehicle_ids) absl::StrAppend(&ids, ids.empty() ? "" : " ", id);
        std::printf("vehicle %lld at frame %lld (period %d), slots 1-9: %s\n",
                    static_cast<long long>(*vehicle), static_cast<long long>(*frame), piece->period,
                    ids.c_str());
      }
#else
      return Fail("this trajpred-client was built without the NGSIM pipeline (model/ngsim)");
#endif
    } else if (args->Has("scene")) {
      absl::StatusOr<std::vector<v1::Scene>> scenes = ReadScenesJson(args->Get("scene"));
      if (!scenes.ok()) return Fail(std::string(scenes.status().message()));
      if (scenes->size() != 1) return Fail("--scene holds a batch: use `batch --scenes`");
      *request.mutable_scene() = scenes->front();
    } else {
      return Fail(
          "predict needs --scene FILE.json (see examples/scene.json) or --ngsim FILE "
          "--vehicle ID --frame F");
    }
    v1::PredictResponse response;
    grpc::ClientContext ctx;
    connection->Prepare(&ctx);
    grpc::Status status = stub->Predict(&ctx, request, &response);
    if (!status.ok()) return Fail(Describe(status));
    if (json) {
      nlohmann::json out = {{"model", response.model().name()},
                            {"version", response.model().version()}};
      nlohmann::json points = nlohmann::json::array();
      for (const v1::Point& p : response.trajectory().points()) points.push_back({p.x(), p.y()});
      out["trajectory"] = points;
      if (truth) {
        nlohmann::json t = nlohmann::json::array();
        for (const v1::Point& p : truth->points()) t.push_back({p.x(), p.y()});
        out["truth"] = t;
      }
      std::printf("%s\n", out.dump().c_str());
      return 0;
    }
    PrintModel(response.model());
    std::printf("ego future (caller's frame, metres):\n");
    if (!truth) {
      PrintTrajectory(response.trajectory());
      return 0;
    }
    std::printf("  %6s %10s %10s %10s %10s %9s\n", "t (s)", "x pred", "y pred", "x true", "y true",
                "error m");
    for (int i = 0; i < response.trajectory().points_size() && i < truth->points_size(); ++i) {
      const v1::Point& p = response.trajectory().points(i);
      const v1::Point& q = truth->points(i);
      std::printf("  %6.1f %10.3f %10.3f %10.3f %10.3f %9.3f\n", 0.5 * (i + 1), p.x(), p.y(), q.x(),
                  q.y(), std::hypot(p.x() - q.x(), p.y() - q.y()));
    }
    return 0;
  }
  if (command == "batch") {
    v1::BatchPredictRequest request;
    request.set_model(args->Get("model"));
    if (args->Has("generate")) {
      absl::StatusOr<int64_t> n = args->GetInt("generate");
      if (!n.ok() || *n < 1) return Fail("--generate needs a positive count");
      std::mt19937_64 rng(*seed);
      for (int64_t i = 0; i < *n; ++i) *request.add_scenes() = GenerateScene(rng);
    } else if (args->Has("scenes")) {
      absl::StatusOr<std::vector<v1::Scene>> scenes = ReadScenesJson(args->Get("scenes"));
      if (!scenes.ok()) return Fail(std::string(scenes.status().message()));
      for (v1::Scene& s : *scenes) *request.add_scenes() = std::move(s);
    } else {
      return Fail("batch needs --scenes FILE.json or --generate N");
    }
    v1::BatchPredictResponse response;
    grpc::ClientContext ctx;
    connection->Prepare(&ctx);
    grpc::Status status = stub->BatchPredict(&ctx, request, &response);
    if (!status.ok()) return Fail(Describe(status));
    int errors = 0;
    nlohmann::json out = {{"model", response.model().name()},
                          {"version", response.model().version()},
                          {"results", nlohmann::json::array()}};
    if (!json) PrintModel(response.model());
    for (int i = 0; i < response.results_size(); ++i) {
      const v1::SceneResult& r = response.results(i);
      if (r.has_error()) {
        ++errors;
        out["results"].push_back({{"error", r.error().message()},
                                  {"slot", r.error().slot()},
                                  {"point", r.error().point()}});
        if (!json) std::printf("scene %d: error: %s\n", i, r.error().message().c_str());
        continue;
      }
      nlohmann::json points = nlohmann::json::array();
      for (const v1::Point& p : r.trajectory().points()) points.push_back({p.x(), p.y()});
      out["results"].push_back({{"trajectory", points}});
      if (!json) {
        const v1::Point& last = r.trajectory().points(r.trajectory().points_size() - 1);
        std::printf("scene %d: at +5.0 s (%.3f, %.3f) m\n", i, last.x(), last.y());
      }
    }
    if (json) {
      std::printf("%s\n", out.dump().c_str());
    } else {
      std::printf("%d scenes, %d predicted, %d with errors\n", response.results_size(),
                  response.results_size() - errors, errors);
    }
    return 0;
  }
  if (command == "info" || command == "list") {
    grpc::ClientContext ctx;
    connection->Prepare(&ctx);
    std::vector<v1::ModelInfo> infos;
    if (command == "info") {
      v1::GetModelInfoRequest request;
      request.set_model(args->Get("model"));
      v1::GetModelInfoResponse response;
      grpc::Status status = stub->GetModelInfo(&ctx, request, &response);
      if (!status.ok()) return Fail(Describe(status));
      infos.push_back(response.info());
    } else {
      v1::ListModelsResponse response;
      grpc::Status status = stub->ListModels(&ctx, v1::ListModelsRequest(), &response);
      if (!status.ok()) return Fail(Describe(status));
      infos.assign(response.models().begin(), response.models().end());
    }
    for (const v1::ModelInfo& m : infos) {
      if (json) {
        std::string s;
        (void)google::protobuf::util::MessageToJsonString(m, &s);
        std::printf("%s\n", s.c_str());
      } else {
        PrintInfo(m);
      }
    }
    return 0;
  }
  if (command == "health") {
    auto health = grpc::health::v1::Health::NewStub(channel);
    grpc::health::v1::HealthCheckRequest request;
    request.set_service(args->Get("service"));
    grpc::health::v1::HealthCheckResponse response;
    grpc::ClientContext ctx;
    connection->Prepare(&ctx);
    grpc::Status status = health->Check(&ctx, request, &response);
    if (!status.ok()) return Fail(Describe(status));
    std::printf(
        "%s\n",
        grpc::health::v1::HealthCheckResponse::ServingStatus_Name(response.status()).c_str());
    return response.status() == grpc::health::v1::HealthCheckResponse::SERVING ? 0 : 1;
  }
  std::fprintf(stderr, "trajpred-client: unknown command '%s'\n", command.c_str());
  return Usage(stderr);
}

}  // namespace
}  // namespace trajpred::client

int main(int argc, char** argv) { return trajpred::client::Run(argc, argv); }
