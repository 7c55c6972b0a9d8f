// trajpred-server: serves named trajectory models over gRPC (trajpred.v1.TrajectoryPredictor),
// hot-reloading their weights files, with health, reflection and Prometheus metrics.
#include <signal.h>

#include <atomic>
#include <cstdio>
#include <fstream>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "absl/synchronization/notification.h"
#include "grpcpp/ext/proto_server_reflection_plugin.h"
#include "grpcpp/grpcpp.h"
#include "grpcpp/health_check_service_interface.h"
#include "util/file_io.h"
#include "model/weights/safetensors.h"
#include "prometheus/exposer.h"
#include "server/event_log.h"
#include "server/inference_queue.h"
#include "server/metrics.h"
#include "server/model_registry.h"
#include "server/model_watcher.h"
#include "server/prediction_service.h"
#include "server/stream_service.h"
#include "train/args.h"

namespace trajpred::server {
namespace {

const std::vector<FlagSpec>& Flags() {
  static const std::vector<FlagSpec> kFlags = {
      {"model",
       "NAME=PATH: serve the safetensors weights at PATH as model NAME (a symlink is followed "
       "and watched)",
       "cnn_lstm=models/cnn_lstm_us101.safetensors", true},
      {"default_model",
       "the model a request without a model name gets (default: the first --model)", ""},
      {"address", "HOST:PORT to serve gRPC on (port 0 picks a free port)", "127.0.0.1:50051"},
      {"metrics_address", "HOST:PORT for Prometheus /metrics over HTTP; empty turns it off",
       "127.0.0.1:9464"},
      {"reload_interval", "seconds between checks of the weights files; 0: only on SIGHUP", "1"},
      {"reload_settle_ms",
       "a weights file modified less than this long ago is left for the next poll (it may be "
       "half-written); SIGHUP skips the wait",
       "100"},
      {"workers", "inference threads (default: the number of cores)", ""},
      {"max_batch", "most scenes one forward pass takes when batching concurrent Predict calls",
       "64"},
      {"max_delay_us", "longest a Predict waits for others to batch with (µs; 0: never waits)",
       "0"},
      {"inline_when_idle",
       "true: a Predict that finds the server idle is computed on the gRPC thread that "
       "received it (no thread hand-off); false: always via the workers",
       "true"},
      {"max_queued_scenes", "scenes waiting for a worker beyond which calls get RESOURCE_EXHAUSTED",
       "16384"},
      {"max_batch_scenes", "most scenes one BatchPredict may carry", "4096"},
      {"max_message_bytes", "largest request or response message", "16777216"},
      {"grace_period", "seconds SIGTERM/SIGINT waits for calls in flight before cancelling them",
       "10"},
      {"log_format", "text or json (one line per event on stderr)", "text"},
      {"tls_cert", "PEM certificate chain: serve TLS instead of plaintext", ""},
      {"tls_key", "PEM private key of --tls_cert", ""},
      {"tls_client_ca", "PEM CA bundle: require and verify client certificates (mTLS)", ""},
      {"auth_token_file",
       "file holding a bearer token every call must present "
       "('authorization: Bearer <token>'; health and reflection stay open)",
       ""},
      {"stream_max_streams", "most concurrent SceneStream calls", "16"},
      {"stream_max_vehicles", "most vehicles one SceneStream frame may carry", "1000"},
      {"stream_forget_after_s", "a streamed vehicle not seen for this long is dropped", "1"},
      {"port_file", "write '<grpc port> <metrics port>' here once serving (for scripts and tests)",
       ""},
      {"help", "print this help", "", false, true},
  };
  return kFlags;
}

// Turns the health service on when the default model serves and off while draining. Called
// from the watcher thread on every load, and from main.
class HealthAndLog : public ReloadListener {
 public:
  HealthAndLog(Metrics* metrics) : metrics_(metrics) {}
  void Attach(ModelRegistry* registry, grpc::HealthCheckServiceInterface* health) {
    registry_.store(registry);
    health_.store(health);
    Update();
  }
  void Drain() {
    draining_.store(true);
    Update();
  }
  void OnLoaded(const ServedModel& model, const ServedModel* previous) override {
    LogEvent("model_loaded",
             {{"model", model.name},
              {"path", model.source_path},
              {"architecture", std::string(ArchitectureName(model.model.architecture))},
              {"version", model.model.version},
              {"previous_version", previous ? previous->model.version : ""}});
    metrics_->RecordReload(model.name, true);
    metrics_->SetModelVersion(model.name, model.model.version,
                              ArchitectureName(model.model.architecture));
    Update();
  }
  void OnRefused(absl::string_view name, absl::string_view path, const absl::Status& why) override {
    LogEvent("model_refused", {{"model", std::string(name)},
                               {"path", std::string(path)},
                               {"error", std::string(why.message())}});
    metrics_->RecordReload(name, false);
  }

 private:
  void Update() {
    ModelRegistry* registry = registry_.load();
    grpc::HealthCheckServiceInterface* health = health_.load();
    if (registry == nullptr || health == nullptr) return;
    const bool serving = registry->DefaultReady() && !draining_.load();
    health->SetServingStatus(serving);
    health->SetServingStatus("trajpred.v1.TrajectoryPredictor", serving);
  }
  Metrics* const metrics_;
  std::atomic<ModelRegistry*> registry_{nullptr};
  std::atomic<grpc::HealthCheckServiceInterface*> health_{nullptr};
  std::atomic<bool> draining_{false};
};

absl::StatusOr<std::string> ReadText(const std::string& path, const char* flag) {
  absl::StatusOr<std::string> bytes = ReadFileBytes(path);
  if (!bytes.ok())
    return absl::InvalidArgumentError(absl::StrCat("--", flag, ": ", bytes.status().message()));
  return *bytes;
}

int Fail(const std::string& message) {
  LogEvent("startup_failed", {{"error", message}});
  return 2;
}

int Run(int argc, char** argv) {
  // Signals are taken by one thread with sigwait, so handlers never run on arbitrary threads.
  // They are blocked first of all, before gRPC (even creating credentials) starts threads, so
  // that every thread inherits the mask.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGHUP);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  absl::StatusOr<Args> args = Args::Parse(argc, argv, 1, Flags());
  if (!args.ok() || args->Has("help")) {
    if (!args.ok())
      std::fprintf(stderr, "trajpred-server: %s\n", std::string(args.status().message()).c_str());
    std::printf(
        "usage: trajpred-server [flags]\n"
        "Serves trajpred.v1.TrajectoryPredictor (docs/API.md); operations in docs/OPERATIONS.md.\n"
        "SIGHUP re-checks the weights files now; SIGTERM/SIGINT drain and exit 0.\n%s",
        Args::Usage(Flags()).c_str());
    return args.ok() ? 0 : 2;
  }
  const std::string log_format = args->Get("log_format");
  if (log_format != "text" && log_format != "json") return Fail("--log_format is text or json");
  SetLogJson(log_format == "json");

  auto number = [&](const char* flag) -> absl::StatusOr<double> { return args->GetDouble(flag); };
  absl::StatusOr<double> reload_interval = number("reload_interval");
  absl::StatusOr<double> grace = number("grace_period");
  absl::StatusOr<int64_t> settle_ms = args->GetInt("reload_settle_ms");
  absl::StatusOr<int64_t> max_batch = args->GetInt("max_batch");
  absl::StatusOr<int64_t> max_delay_us = args->GetInt("max_delay_us");
  absl::StatusOr<int64_t> max_queued = args->GetInt("max_queued_scenes");
  absl::StatusOr<int64_t> max_batch_scenes = args->GetInt("max_batch_scenes");
  absl::StatusOr<int64_t> max_message = args->GetInt("max_message_bytes");
  for (const absl::Status& s :
       {reload_interval.status(), grace.status(), max_batch.status(), max_delay_us.status(),
        max_queued.status(), max_batch_scenes.status(), max_message.status()}) {
    if (!s.ok()) return Fail(std::string(s.message()));
  }
  int64_t workers = std::max(1u, std::thread::hardware_concurrency());
  if (args->Has("workers")) {
    absl::StatusOr<int64_t> w = args->GetInt("workers");
    if (!w.ok()) return Fail(std::string(w.status().message()));
    workers = *w;
  }
  if (*reload_interval < 0 || *grace < 0 || *settle_ms < 0 || *max_batch < 1 || *max_delay_us < 0 ||
      *max_queued < 1 || *max_batch_scenes < 1 || *max_message < 1024 ||
      *max_message > (int64_t{1} << 31) - 1 || workers < 1 || workers > 256) {
    return Fail("a numeric flag is out of range (see --help)");
  }

  Metrics metrics;
  HealthAndLog listener(&metrics);
  ModelRegistry::Options registry_options;
  registry_options.settle = absl::Milliseconds(*settle_ms);
  ModelRegistry registry(registry_options, &listener);
  for (const std::string& spec : args->GetAll("model")) {
    std::vector<std::string> parts = absl::StrSplit(spec, absl::MaxSplits('=', 1));
    if (parts.size() != 2) return Fail(absl::StrCat("--model '", spec, "' is not NAME=PATH"));
    if (absl::Status s = registry.Add(parts[0], parts[1]); !s.ok())
      return Fail(std::string(s.message()));
  }
  if (args->Has("default_model")) {
    if (absl::Status s = registry.SetDefault(args->Get("default_model")); !s.ok()) {
      return Fail(std::string(s.message()));
    }
  }
  std::string token;
  if (args->Has("auth_token_file")) {
    absl::StatusOr<std::string> t = ReadText(args->Get("auth_token_file"), "auth_token_file");
    if (!t.ok()) return Fail(std::string(t.status().message()));
    token = std::string(absl::StripAsciiWhitespace(*t));
    if (token.empty()) return Fail("--auth_token_file is empty");
  }
  std::shared_ptr<grpc::ServerCredentials> credentials = grpc::InsecureServerCredentials();
  if (args->Has("tls_cert") || args->Has("tls_key") || args->Has("tls_client_ca")) {
    if (!args->Has("tls_cert") || !args->Has("tls_key"))
      return Fail("TLS needs --tls_cert and --tls_key");
    absl::StatusOr<std::string> cert = ReadText(args->Get("tls_cert"), "tls_cert");
    absl::StatusOr<std::string> key = ReadText(args->Get("tls_key"), "tls_key");
    if (!cert.ok()) return Fail(std::string(cert.status().message()));
    if (!key.ok()) return Fail(std::string(key.status().message()));
    grpc::SslServerCredentialsOptions ssl(GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE);
    ssl.pem_key_cert_pairs.push_back({*key, *cert});
    if (args->Has("tls_client_ca")) {
      absl::StatusOr<std::string> ca = ReadText(args->Get("tls_client_ca"), "tls_client_ca");
      if (!ca.ok()) return Fail(std::string(ca.status().message()));
      ssl.pem_root_certs = *ca;
      ssl.client_certificate_request = GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY;
    }
    credentials = grpc::SslServerCredentials(ssl);
  }

  registry.Poll(/*ignore_settle=*/true);  // the first load, before the port opens
  InferenceQueue::Options queue_options;
  queue_options.workers = static_cast<int>(workers);
  queue_options.max_batch = static_cast<int>(*max_batch);
  queue_options.max_delay = absl::Microseconds(*max_delay_us);
  queue_options.max_queued_scenes = *max_queued;
  if (args->Get("inline_when_idle") != "true" && args->Get("inline_when_idle") != "false") {
    return Fail("--inline_when_idle is true or false");
  }
  queue_options.inline_when_idle = args->Get("inline_when_idle") == "true";
  InferenceQueue queue(queue_options, [&metrics](int scenes) { metrics.RecordBatch(scenes); });
  PredictionService::Options service_options;
  service_options.max_batch_scenes = static_cast<int>(*max_batch_scenes);
  service_options.bearer_token = token;
  PredictionService service(&registry, &queue, &metrics, service_options);
  StreamService::Options stream_options;
  absl::StatusOr<int64_t> max_streams = args->GetInt("stream_max_streams");
  absl::StatusOr<int64_t> max_vehicles = args->GetInt("stream_max_vehicles");
  absl::StatusOr<double> forget_s = args->GetDouble("stream_forget_after_s");
  if (!max_streams.ok() || !max_vehicles.ok() || !forget_s.ok() || *max_streams < 0 ||
      *max_vehicles < 1 || *max_vehicles > 100000 || !(*forget_s > 0 && *forget_s <= 3600)) {
    return Fail(
        "--stream_max_streams, --stream_max_vehicles or --stream_forget_after_s is out of "
        "range (see --help)");
  }
  stream_options.max_streams = static_cast<int>(*max_streams);
  stream_options.tracks.max_vehicles = static_cast<int>(*max_vehicles);
  stream_options.tracks.max_tracked = static_cast<int>(*max_vehicles) * 4;
  stream_options.tracks.forget_after_us = static_cast<int64_t>(*forget_s * 1e6);
  stream_options.bearer_token = token;
  StreamService stream_service(&registry, &queue, stream_options);

  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  int port = 0;
  builder.AddListeningPort(args->Get("address"), credentials, &port);
  builder.SetMaxReceiveMessageSize(static_cast<int>(*max_message));
  builder.SetMaxSendMessageSize(static_cast<int>(*max_message));
  builder.RegisterService(&service);
  builder.RegisterService(&stream_service);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (server == nullptr || port == 0) {
    return Fail(absl::StrCat("cannot listen on ", args->Get("address")));
  }
  listener.Attach(&registry, server->GetHealthCheckService());

  std::unique_ptr<prometheus::Exposer> exposer;
  int metrics_port = 0;
  if (!args->Get("metrics_address").empty()) {
    try {
      exposer = std::make_unique<prometheus::Exposer>(args->Get("metrics_address"));
    } catch (const std::exception& e) {
      return Fail(
          absl::StrCat("cannot serve metrics on ", args->Get("metrics_address"), ": ", e.what()));
    }
    exposer->RegisterCollectable(metrics.registry());
    std::vector<int> ports = exposer->GetListeningPorts();
    if (!ports.empty()) metrics_port = ports.front();
  }
  if (args->Has("port_file")) {
    const std::string path = args->Get("port_file");
    const std::string tmp = path + ".tmp";
    std::ofstream(tmp) << port << " " << metrics_port << "\n";
    std::rename(tmp.c_str(), path.c_str());
  }

  ModelWatcher watcher(&registry, absl::Seconds(*reload_interval));
  std::string models;
  for (const ModelStatus& s : registry.List())
    absl::StrAppend(&models, models.empty() ? "" : ",", s.name);
  LogEvent("serving",
           {{"address", args->Get("address")},
            {"port", absl::StrCat(port)},
            {"metrics_port", absl::StrCat(metrics_port)},
            {"models", models},
            {"default_model", registry.default_name()},
            {"tls", args->Has("tls_cert") ? (args->Has("tls_client_ca") ? "mtls" : "tls") : "off"},
            {"auth", token.empty() ? "off" : "bearer"},
            {"workers", absl::StrCat(workers)},
            {"max_batch", absl::StrCat(*max_batch)},
            {"max_delay_us", absl::StrCat(*max_delay_us)}});

  for (;;) {
    int sig = 0;
    if (sigwait(&signals, &sig) != 0) continue;
    if (sig == SIGHUP) {
      LogEvent("reload_requested", {{"signal", "SIGHUP"}});
      watcher.TriggerNow();
      continue;
    }
    LogEvent("drain_started",
             {{"signal", sig == SIGTERM ? "SIGTERM" : "SIGINT"},
              {"in_flight", absl::StrCat(service.calls_started() - service.calls_finished())},
              {"grace_period_s", absl::StrCat(*grace)}});
    break;
  }
  listener.Drain();
  server->Shutdown(std::chrono::system_clock::now() +
                   std::chrono::milliseconds(static_cast<int64_t>(*grace * 1000)));
  watcher.Stop();
  queue.Stop();
  LogEvent("drained", {{"calls_started", absl::StrCat(service.calls_started())},
                       {"calls_finished", absl::StrCat(service.calls_finished())}});
  return 0;
}

}  // namespace
}  // namespace trajpred::server

int main(int argc, char** argv) { return trajpred::server::Run(argc, argv); }
