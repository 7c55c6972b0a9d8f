// trajpred-client: one-off calls to a trajpred-server, and the replay of an NGSIM file as a
// traffic-management centre would stream it. `trajpred-client COMMAND --help` lists the flags of
// one command; a flag of another command is refused. Exit codes: 0 done (health: SERVING), 1 the
// call or its input failed (health: not SERVING), 2 a usage error.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/time/time.h"
#include "client/connection.h"
#include "client/generated_scenes.h"
#include "client/ngsim_scene.h"
#include "client/replay.h"
#include "client/scene_json.h"
#include "client/shared_flags.h"
#include "google/protobuf/util/json_util.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "proto/codec/scene_codec.h"
#include "trajpred/v1/trajpred.grpc.pb.h"
#include "util/flags.h"

ABSL_FLAG(std::string, scene, "",
          "JSON scene in metres ({\"tracks\": [[[x,y]×16]×9]}), e.g. examples/scene.json");
ABSL_FLAG(std::optional<int32_t>, vehicle, std::nullopt, "with --ngsim: the ego's Vehicle_ID");
ABSL_FLAG(std::optional<int32_t>, frame, std::nullopt, "with --ngsim: the current Frame_ID t");
ABSL_FLAG(std::string, scenes, "", "JSON batch of scenes ({\"scenes\": [scene, …]})");
ABSL_FLAG(std::optional<int32_t>, generate, std::nullopt,
          "send this many generated scenes (1 to 65536) instead of --scenes");
ABSL_FLAG(int32_t, seed, 1, "random seed of the generated scenes");
ABSL_FLAG(std::string, service, "", "the service to ask about (\"\" = the whole server)");
ABSL_FLAG(bool, json, false, "print the response as JSON");
ABSL_FLAG(std::string, wire, "typed",
          "typed (Scene and Trajectory messages) or packed (one float64 byte string each way)");

namespace trajpred::client {
namespace {

namespace v1 = trajpred::v1;

constexpr char kProgram[] = "trajpred-client";
constexpr int kMaxGenerated = 65536;

int CommandUsageError(absl::string_view command, absl::string_view message) {
  return UsageError(absl::StrCat(kProgram, " ", command), message);
}

int Fail(const std::string& what) {
  std::fprintf(stderr, "%s: %s\n", kProgram, what.c_str());
  return 1;
}

// The connection of the flags; nullopt after reporting the usage error.
std::optional<Connection> Connect(absl::string_view command) {
  absl::StatusOr<Connection> connection = Connection::FromFlags();
  if (!connection.ok()) {
    CommandUsageError(command, connection.status().message());
    return std::nullopt;
  }
  return *std::move(connection);
}

// One unary call on a new channel, with the connection's deadline and token.
template <typename Stub, typename Request, typename Response>
grpc::Status Call(const Connection& connection,
                  grpc::Status (Stub::*method)(grpc::ClientContext*, const Request&, Response*),
                  const Request& request, Response* response) {
  grpc::ClientContext ctx;
  connection.Prepare(&ctx);
  Stub stub(connection.NewChannel());
  return (stub.*method)(&ctx, request, response);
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
  // The count includes the load at start: "reloads 1" for a model never reloaded misled.
  std::printf("  loads %lld (the first at start), reloads refused %lld\n",
              static_cast<long long>(m.reloads()), static_cast<long long>(m.reload_failures()));
  if (!m.last_reload_error().empty()) {
    std::printf(
        "  last refusal (%s): %s\n",
        absl::FormatTime(absl::FromUnixMillis(m.last_reload_error_unix_ms()), absl::UTCTimeZone())
            .c_str(),
        m.last_reload_error().c_str());
  }
  // A protobuf map's order differs from one message to the next; sorted, the lines are the same
  // for every command and every run.
  const std::map<std::string, std::string> metadata(m.metadata().begin(), m.metadata().end());
  for (const auto& [k, v] : metadata) std::printf("  metadata %s = %s\n", k.c_str(), v.c_str());
}

nlohmann::json PointsJson(const v1::Trajectory& t) {
  nlohmann::json points = nlohmann::json::array();
  for (const v1::Point& p : t.points()) points.push_back({p.x(), p.y()});
  return points;
}

// The quantities outside the trained range as JSON: [{"quantity", "value", "trained_low",
// "trained_high"}].
nlohmann::json ExcessJson(const google::protobuf::RepeatedPtrField<v1::RangeExcess>& excess) {
  nlohmann::json out = nlohmann::json::array();
  for (const v1::RangeExcess& e : excess) {
    out.push_back({{"quantity", e.quantity()},
                   {"value", e.value()},
                   {"trained_low", e.trained_low()},
                   {"trained_high", e.trained_high()}});
  }
  return out;
}

// One warning line on stderr per quantity outside the model's trained range.
void WarnOutsideTrainedRange(const std::string& what,
                             const google::protobuf::RepeatedPtrField<v1::RangeExcess>& excess) {
  for (const v1::RangeExcess& e : excess) {
    const std::string excess =
        std::isnan(e.value())
            ? absl::StrCat(e.quantity(),
                           " is outside the model's trained range (the packed form carries no "
                           "values)")
            : absl::StrFormat("%s %.2f is outside the model's trained range [%.2f, %.2f]",
                              e.quantity(), e.value(), e.trained_low(), e.trained_high());
    std::fprintf(stderr, "%s: warning: %s: %s; the prediction is an extrapolation\n", kProgram,
                 what.c_str(), excess.c_str());
  }
}

// The prediction, beside the recorded future when there is one.
void PrintPrediction(const v1::PredictResponse& response,
                     const std::optional<v1::Trajectory>& truth, bool json) {
  WarnOutsideTrainedRange("the scene", response.range_excess());
  if (json) {
    nlohmann::json out = {{"model", response.model().name()},
                          {"version", response.model().version()},
                          {"trajectory", PointsJson(response.trajectory())}};
    if (truth) out["truth"] = PointsJson(*truth);
    if (response.outside_trained_range()) {
      out["outside_trained_range"] = ExcessJson(response.range_excess());
    }
    std::printf("%s\n", out.dump().c_str());
    return;
  }
  PrintModel(response.model());
  std::printf("ego future (caller's frame, metres):\n");
  if (!truth) {
    PrintTrajectory(response.trajectory());
    return;
  }
  std::printf("  %6s %10s %10s %10s %10s %9s\n", "t (s)", "x pred", "y pred", "x true", "y true",
              "error m");
  for (int i = 0; i < response.trajectory().points_size() && i < truth->points_size(); ++i) {
    const v1::Point& p = response.trajectory().points(i);
    const v1::Point& q = truth->points(i);
    std::printf("  %6.1f %10.3f %10.3f %10.3f %10.3f %9.3f\n", 0.5 * (i + 1), p.x(), p.y(), q.x(),
                q.y(), std::hypot(p.x() - q.x(), p.y() - q.y()));
  }
}

// --wire: whether to send the packed form; nullopt after reporting a usage error.
std::optional<bool> PackedWire(absl::string_view command) {
  const std::string wire = absl::GetFlag(FLAGS_wire);
  if (wire == "typed" || wire == "packed") return wire == "packed";
  CommandUsageError(command, absl::StrCat("--wire must be typed or packed, got '", wire, "'"));
  return std::nullopt;
}

// Moves `scenes` into `packed`; the error names the scene whose shape the form cannot carry.
absl::Status Pack(const google::protobuf::RepeatedPtrField<v1::Scene>& scenes,
                  v1::PackedScenes* packed) {
  packed->set_count(scenes.size());
  for (int i = 0; i < scenes.size(); ++i) {
    if (absl::Status s = api::AppendPackedScene(scenes[i], packed->mutable_xy()); !s.ok()) {
      return absl::InvalidArgumentError(
          absl::StrCat("--wire=packed: scenes[", i, "]: ", s.message()));
    }
  }
  return absl::OkStatus();
}

// The typed results of a packed BatchPredict response, so that both forms print alike.
void UnpackResults(v1::BatchPredictResponse* response) {
  const v1::PackedTrajectories& packed = response->packed_trajectories();
  std::vector<const v1::SceneError*> errors(packed.count(), nullptr);
  for (const v1::SceneError& e : response->packed_errors()) {
    if (e.scene() >= 0 && e.scene() < packed.count()) errors[e.scene()] = &e;
  }
  for (int i = 0; i < packed.count(); ++i) {
    v1::SceneResult* r = response->add_results();
    if (errors[i] != nullptr) {
      *r->mutable_error() = *errors[i];
    } else {
      api::UnpackFuture(packed.xy().data() + i * api::kPackedFutureBytes, r->mutable_trajectory());
      // A server older than the range flags sends none.
      const std::string& flags = response->packed_outside_trained_range();
      if (static_cast<int>(flags.size()) == packed.count() && flags[i] != 0) {
        r->set_outside_trained_range(true);
        api::AddPackedRangeExcesses(static_cast<RangeFlags>(flags[i]), r->mutable_range_excess());
      }
    }
  }
}

int Predict(const std::vector<std::string>&) {
  const std::string scene_path = absl::GetFlag(FLAGS_scene);
  const std::string ngsim_path = absl::GetFlag(FLAGS_ngsim);
  const std::optional<int32_t> vehicle = absl::GetFlag(FLAGS_vehicle);
  const std::optional<int32_t> frame = absl::GetFlag(FLAGS_frame);
  const std::optional<int32_t> period = absl::GetFlag(FLAGS_period);
  if (scene_path.empty() == ngsim_path.empty()) {
    return CommandUsageError("predict",
                             "needs either --scene FILE.json (see examples/scene.json) or "
                             "--ngsim FILE --vehicle ID --frame F");
  }
  if (ngsim_path.empty() && (vehicle || frame || period)) {
    return CommandUsageError("predict", "--vehicle, --frame and --period go with --ngsim");
  }
  if (!ngsim_path.empty() && !(vehicle && frame)) {
    return CommandUsageError("predict", "--ngsim needs --vehicle ID and --frame F");
  }
  if (period && *period < 0) {
    return CommandUsageError("predict", absl::StrCat("--period must be >= 0, got ", *period));
  }
  const std::optional<bool> packed = PackedWire("predict");
  if (!packed) return 2;
  const std::optional<Connection> connection = Connect("predict");
  if (!connection) return 2;
  const bool json = absl::GetFlag(FLAGS_json);

  v1::PredictRequest request;
  request.set_model(absl::GetFlag(FLAGS_model));
  std::optional<v1::Trajectory> truth;
  if (!ngsim_path.empty()) {
    absl::StatusOr<NgsimScene> piece =
        SceneFromNgsim(ngsim_path, *vehicle, *frame, period.value_or(-1));
    if (!piece.ok()) return Fail(std::string(piece.status().message()));
    *request.mutable_scene() = piece->scene;
    truth = piece->truth;
    if (!json) {
      std::printf("vehicle %d at frame %d (period %d), slots 1-9: %s\n", *vehicle, *frame,
                  piece->period, absl::StrJoin(piece->vehicle_ids, " ").c_str());
    }
  } else {
    absl::StatusOr<std::vector<v1::Scene>> scenes = ReadScenesJson(scene_path);
    if (!scenes.ok()) return Fail(std::string(scenes.status().message()));
    if (scenes->size() != 1) return Fail("--scene holds a batch: use `batch --scenes`");
    *request.mutable_scene() = scenes->front();
  }
  if (*packed) {
    google::protobuf::RepeatedPtrField<v1::Scene> one;
    *one.Add() = request.scene();
    if (absl::Status s = Pack(one, request.mutable_packed_scene()); !s.ok()) {
      return Fail(std::string(s.message()));
    }
    request.clear_scene();
    request.set_packed_response(true);
  }
  v1::PredictResponse response;
  grpc::Status status =
      Call(*connection, &v1::TrajectoryPredictor::Stub::Predict, request, &response);
  if (!status.ok()) return Fail(connection->Describe(status));
  if (*packed) {
    if (response.packed_trajectory().xy().size() != api::kPackedFutureBytes) {
      return Fail("the server sent no packed trajectory (does it know the packed form?)");
    }
    api::UnpackFuture(response.packed_trajectory().xy().data(), response.mutable_trajectory());
  }
  PrintPrediction(response, truth, json);
  return 0;
}

int Batch(const std::vector<std::string>&) {
  const std::string scenes_path = absl::GetFlag(FLAGS_scenes);
  const std::optional<int32_t> generate = absl::GetFlag(FLAGS_generate);
  if (scenes_path.empty() == !generate) {
    return CommandUsageError("batch", "needs either --scenes FILE.json or --generate N");
  }
  if (generate && (*generate < 1 || *generate > kMaxGenerated)) {
    return CommandUsageError("batch", absl::StrCat("--generate must be between 1 and ",
                                                   kMaxGenerated, ", got ", *generate));
  }
  const std::optional<bool> packed = PackedWire("batch");
  if (!packed) return 2;
  const std::optional<Connection> connection = Connect("batch");
  if (!connection) return 2;
  const bool json = absl::GetFlag(FLAGS_json);

  v1::BatchPredictRequest request;
  request.set_model(absl::GetFlag(FLAGS_model));
  if (generate) {
    std::mt19937_64 rng(absl::GetFlag(FLAGS_seed));
    for (int32_t i = 0; i < *generate; ++i) *request.add_scenes() = GenerateScene(rng);
  } else {
    absl::StatusOr<std::vector<v1::Scene>> scenes = ReadScenesJson(scenes_path);
    if (!scenes.ok()) return Fail(std::string(scenes.status().message()));
    for (v1::Scene& s : *scenes) *request.add_scenes() = std::move(s);
  }
  if (*packed) {
    if (absl::Status s = Pack(request.scenes(), request.mutable_packed_scenes()); !s.ok()) {
      return Fail(std::string(s.message()));
    }
    request.clear_scenes();
    request.set_packed_response(true);
  }
  v1::BatchPredictResponse response;
  grpc::Status status =
      Call(*connection, &v1::TrajectoryPredictor::Stub::BatchPredict, request, &response);
  if (!status.ok()) return Fail(connection->Describe(status));
  if (*packed) {
    const v1::PackedTrajectories& futures = response.packed_trajectories();
    if (futures.count() < 0 ||
        futures.xy().size() != static_cast<size_t>(futures.count()) * api::kPackedFutureBytes) {
      return Fail("the server sent a malformed packed response (does it know the packed form?)");
    }
    UnpackResults(&response);
  }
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
    out["results"].push_back({{"trajectory", PointsJson(r.trajectory())}});
    if (r.outside_trained_range()) {
      out["results"].back()["outside_trained_range"] = ExcessJson(r.range_excess());
    }
    if (!json) {
      const v1::Point& last = r.trajectory().points(r.trajectory().points_size() - 1);
      std::printf("scene %d: at +5.0 s (%.3f, %.3f) m%s\n", i, last.x(), last.y(),
                  r.outside_trained_range() ? " (outside the trained range)" : "");
    }
    WarnOutsideTrainedRange(absl::StrCat("scene ", i), r.range_excess());
  }
  if (json) {
    std::printf("%s\n", out.dump().c_str());
  } else {
    std::printf("%d scenes, %d predicted, %d with errors\n", response.results_size(),
                response.results_size() - errors, errors);
  }
  return 0;
}

// ModelInfo as protobuf's JSON, its metadata sorted by key: the printer writes a map in the map's
// own order, which differs from one message to the next.
std::string InfoJson(const v1::ModelInfo& m) {
  std::string s;
  (void)google::protobuf::util::MessageToJsonString(m, &s);
  nlohmann::ordered_json j = nlohmann::ordered_json::parse(s);
  if (j.contains("metadata")) {
    std::map<std::string, nlohmann::ordered_json> sorted;
    for (const auto& [key, value] : j["metadata"].items()) sorted[key] = value;
    j["metadata"] = sorted;
  }
  return j.dump();
}

void PrintInfos(const std::vector<v1::ModelInfo>& infos) {
  for (const v1::ModelInfo& m : infos) {
    if (absl::GetFlag(FLAGS_json)) {
      std::printf("%s\n", InfoJson(m).c_str());
    } else {
      PrintInfo(m);
    }
  }
}

int Info(const std::vector<std::string>&) {
  const std::optional<Connection> connection = Connect("info");
  if (!connection) return 2;
  v1::GetModelInfoRequest request;
  request.set_model(absl::GetFlag(FLAGS_model));
  v1::GetModelInfoResponse response;
  grpc::Status status =
      Call(*connection, &v1::TrajectoryPredictor::Stub::GetModelInfo, request, &response);
  if (!status.ok()) return Fail(connection->Describe(status));
  PrintInfos({response.info()});
  return 0;
}

int List(const std::vector<std::string>&) {
  const std::optional<Connection> connection = Connect("list");
  if (!connection) return 2;
  v1::ListModelsResponse response;
  grpc::Status status = Call(*connection, &v1::TrajectoryPredictor::Stub::ListModels,
                             v1::ListModelsRequest(), &response);
  if (!status.ok()) return Fail(connection->Describe(status));
  PrintInfos({response.models().begin(), response.models().end()});
  return 0;
}

int Health(const std::vector<std::string>&) {
  std::optional<Connection> connection = Connect("health");
  if (!connection) return 2;
  connection->DisableClientHealthChecking();
  grpc::health::v1::HealthCheckRequest request;
  request.set_service(absl::GetFlag(FLAGS_service));
  grpc::health::v1::HealthCheckResponse response;
  grpc::Status status =
      Call(*connection, &grpc::health::v1::Health::Stub::Check, request, &response);
  if (!status.ok()) return Fail(connection->Describe(status));
  std::printf("%s\n",
              grpc::health::v1::HealthCheckResponse::ServingStatus_Name(response.status()).c_str());
  return response.status() == grpc::health::v1::HealthCheckResponse::SERVING ? 0 : 1;
}

int ExampleScene(const std::vector<std::string>&) {
  std::mt19937_64 rng(absl::GetFlag(FLAGS_seed));
  std::printf("%s", SceneToJson(GenerateScene(rng)).c_str());
  return 0;
}

// `names` followed by the connection flags.
std::vector<std::string> WithConnection(std::vector<std::string> names) {
  for (std::string& name : ConnectionFlagNames()) names.push_back(std::move(name));
  return names;
}

// No command takes positional arguments: a stray word is most often the value of a switch
// written apart from it (`--json false`), which would otherwise be ignored.
std::function<int(const std::vector<std::string>&)> NoPositionals(
    std::string command, std::function<int(const std::vector<std::string>&)> run) {
  return [command = std::move(command),
          run = std::move(run)](const std::vector<std::string>& args) {
    if (!args.empty()) {
      return CommandUsageError(
          command, absl::StrCat("takes no positional arguments, got '", absl::StrJoin(args, " "),
                                "' (a switch's value goes as --name=value)"));
    }
    return run(args);
  };
}

int Run(int argc, char** argv) {
  std::vector<Command> commands = {
      {"predict", "predict the ego's next 5 s for one scene (JSON, or built from an NGSIM file)",
       "usage: trajpred-client predict --scene FILE.json [flags]\n"
       "       trajpred-client predict --ngsim FILE --vehicle ID --frame F [flags]\n"
       "Predicts the ego's next 5 s; with --ngsim the scene is built by the dataset pipeline and\n"
       "the vehicle's recorded future is printed beside the prediction.",
       WithConnection({"scene", "ngsim", "vehicle", "frame", "period", "model", "wire", "json"}),
       Predict},
      {"batch", "predict many scenes in one call (a JSON batch, or generated scenes)",
       "usage: trajpred-client batch (--scenes FILE.json | --generate N) [flags]\n"
       "Sends the scenes in one BatchPredict call; a bad scene gets its own error.",
       WithConnection({"scenes", "generate", "seed", "model", "wire", "json"}), Batch},
      {"info", "what a model serves: architecture, weights version, reloads",
       "usage: trajpred-client info [--model NAME] [flags]", WithConnection({"model", "json"}),
       Info},
      {"list", "every model the server holds", "usage: trajpred-client list [flags]",
       WithConnection({"json"}), List},
      {"health", "SERVING or NOT_SERVING (exit 0 only when SERVING)",
       "usage: trajpred-client health [--service NAME] [flags]", WithConnection({"service"}),
       Health},
      {"example-scene",
       "print a plausible generated scene as JSON (metres)",
       "usage: trajpred-client example-scene [--seed S]",
       {"seed"},
       ExampleScene},
      ReplayCommand(),
      ScoreCommand(),
  };
  for (Command& command : commands)
    command.run = NoPositionals(command.name, std::move(command.run));
  return RunCommand(argc, argv, kProgram,
                    "usage: trajpred-client COMMAND [flags]\n"
                    "Calls a trajpred-server. Scenes are in metres in any fixed road frame (x "
                    "lateral, y along the road); see docs/API.md.",
                    commands);
}

}  // namespace
}  // namespace trajpred::client

int main(int argc, char** argv) { return trajpred::client::Run(argc, argv); }
