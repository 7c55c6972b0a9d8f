#include "server/server.h"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <thread>
#include <utility>

#include "absl/container/flat_hash_set.h"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "grpcpp/ext/proto_server_reflection_plugin.h"
#include "grpcpp/grpcpp.h"
#include "grpcpp/health_check_service_interface.h"
#include "grpcpp/resource_quota.h"
#include "model/core/architecture.h"
#include "prometheus/exposer.h"
#include "proto/codec/stream_codec.h"
#include "server/event_log.h"
#include "server/inference_queue.h"
#include "server/listen_address.h"
#include "server/listener_watch.h"
#include "server/metrics.h"
#include "server/model_registry.h"
#include "server/model_watcher.h"
#include "server/prediction_service.h"
#include "server/protobuf_log.h"
#include "server/stream/stream_service.h"
#include "server/token_check.h"
#include "util/cpu_limit.h"

namespace trajpred::server {
namespace {

// How long after the grace period gRPC cancels what is left; the unary calls answered at the end
// of the grace period are sent meanwhile.
constexpr absl::Duration kCancelAfterGrace = absl::Seconds(1);

absl::Status InRange(absl::string_view flag, int64_t value, int64_t low, int64_t high) {
  if (value >= low && value <= high) return absl::OkStatus();
  return absl::InvalidArgumentError(
      absl::StrCat("--", flag, " must be between ", low, " and ", high, ", got ", value));
}

absl::Status InRange(absl::string_view flag, absl::Duration value, absl::Duration low,
                     absl::Duration high) {
  if (value >= low && value <= high) return absl::OkStatus();
  return absl::InvalidArgumentError(
      absl::StrCat("--", flag, " must be between ", absl::FormatDuration(low), " and ",
                   absl::FormatDuration(high), ", got ", absl::FormatDuration(value)));
}

absl::Status CheckPem(absl::string_view flag, absl::string_view pem) {
  if (absl::StrContains(pem, "-----BEGIN ")) return absl::OkStatus();
  return absl::InvalidArgumentError(
      absl::StrCat("--", flag, " holds no PEM block (-----BEGIN ...-----)"));
}

// Written to a temporary file renamed into place, so that a reader never sees half of it.
absl::Status WritePortFile(const std::string& path, int port, int metrics_port) {
  const std::string tmp = path + ".tmp";
  auto failed = [&](const std::string& what) {
    return absl::FailedPreconditionError(
        absl::StrCat("cannot write --port_file ", path, ": ", what, std::strerror(errno)));
  };
  std::FILE* out = std::fopen(tmp.c_str(), "w");
  if (out == nullptr) return failed(absl::StrCat("cannot create ", tmp, ": "));
  const bool written = std::fprintf(out, "%d %d\n", port, metrics_port) > 0;
  if (std::fclose(out) != 0 || !written) {
    std::remove(tmp.c_str());
    return failed("");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    return failed("");
  }
  return absl::OkStatus();
}

// Every gRPC-level bound of `options` (the calls-in-flight bound is the service's).
void AddResourceBounds(const Server::Options& options, grpc::ServerBuilder* builder) {
  grpc::ResourceQuota quota("trajpred-server");
  quota.Resize(static_cast<size_t>(options.grpc_memory_bytes));
  quota.SetMaxThreads(options.grpc_max_threads);
  builder->SetResourceQuota(quota);
  builder->AddChannelArgument(GRPC_ARG_MAX_CONCURRENT_STREAMS, options.max_concurrent_streams);
  builder->AddChannelArgument(
      GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS,
      static_cast<int>(absl::ToInt64Milliseconds(options.keepalive_min_ping_interval)));
  builder->AddChannelArgument(GRPC_ARG_HTTP2_MAX_PING_STRIKES, options.keepalive_max_ping_strikes);
  if (options.max_connection_idle > absl::ZeroDuration()) {
    builder->AddChannelArgument(
        GRPC_ARG_MAX_CONNECTION_IDLE_MS,
        static_cast<int>(absl::ToInt64Milliseconds(options.max_connection_idle)));
  }
}

}  // namespace

absl::Status Server::Options::Validate() const {
  if (models.empty()) return absl::InvalidArgumentError("--model names no model (NAME=PATH,...)");
  absl::flat_hash_set<absl::string_view> names;
  std::vector<absl::string_view> ordered;
  for (const Model& m : models) {
    if (m.name.empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat("--model entry for '", m.path, "' has an empty name"));
    }
    if (m.path.empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat("--model entry '", m.name, "' has an empty path"));
    }
    if (!names.insert(m.name).second) {
      return absl::InvalidArgumentError(absl::StrCat("--model names '", m.name, "' twice"));
    }
    ordered.push_back(m.name);
  }
  if (!default_model.empty() && !names.contains(default_model)) {
    return absl::InvalidArgumentError(absl::StrCat("--default_model '", default_model,
                                                   "' is not one of the --model names (",
                                                   absl::StrJoin(ordered, ", "), ")"));
  }
  if (absl::Status s = CheckListenAddress("--address", address, /*unix_ok=*/true); !s.ok()) {
    return s;
  }
  if (!metrics_address.empty()) {
    if (absl::Status s = CheckListenAddress("--metrics_address", metrics_address); !s.ok()) {
      return s;
    }
  }
  for (const absl::Status& s : {
           InRange("reload_interval", reload_interval, absl::ZeroDuration(), absl::Hours(24)),
           InRange("reload_settle", reload_settle, absl::ZeroDuration(), absl::Minutes(1)),
           InRange("max_weights_bytes", max_weights_bytes, 1024, int64_t{16} << 30),
           InRange("workers", workers, 0, 256),
           InRange("max_batch", max_batch, 1, 65536),
           InRange("max_delay", max_delay, absl::ZeroDuration(), absl::Seconds(1)),
           InRange("max_queued_scenes", max_queued_scenes, 1, 1 << 24),
           InRange("max_batch_scenes", max_batch_scenes, 1, 65536),
           InRange("max_message_bytes", max_message_bytes, 1024, (int64_t{1} << 31) - 1),
           InRange("grace_period", grace_period, absl::ZeroDuration(), absl::Hours(1)),
           InRange("drain_delay", drain_delay, absl::ZeroDuration(), absl::Hours(1)),
           InRange("stream_max_streams", stream_max_streams, 0, 4096),
           InRange("max_concurrent_calls", max_concurrent_calls, 1, 1 << 20),
           InRange("max_concurrent_streams", max_concurrent_streams, 1, 1 << 20),
           InRange("grpc_memory_bytes", grpc_memory_bytes, int64_t{16} << 20, int64_t{1} << 40),
           InRange("grpc_max_threads", grpc_max_threads, 8, 65536),
           InRange("keepalive_min_ping_interval", keepalive_min_ping_interval, absl::Seconds(1),
                   absl::Hours(24)),
           InRange("keepalive_max_ping_strikes", keepalive_max_ping_strikes, 1, 100),
           InRange("max_connection_idle", max_connection_idle, absl::ZeroDuration(),
                   absl::Hours(24)),
           InRange("stream_max_vehicles", stream_max_vehicles, 1, 100000),
           InRange("max_undelivered_per_connection", max_undelivered_per_connection, 1, 1048576),
       }) {
    if (!s.ok()) return s;
  }
  // A server that takes frames of stream_max_vehicles must be able to send their answer in the
  // smallest form (packed, every vehicle predicted); larger answers (typed, or with many
  // incomplete vehicles) are then checked frame by frame.
  if (stream_max_streams > 0) {
    // The built-in fallback goes by its architecture's name.
    size_t longest_name = ArchitectureName(Architecture::kConstantVelocity).size();
    for (const Model& m : models) longest_name = std::max(longest_name, m.name.size());
    const int64_t needed = api::PackedFrameResultBytes(stream_max_vehicles, longest_name);
    if (needed > max_message_bytes) {
      const int64_t fit =
          std::max<int64_t>(0, (max_message_bytes - api::PackedFrameResultBytes(0, longest_name)) /
                                   api::kPackedPredictionRowBytes);
      return absl::InvalidArgumentError(absl::StrCat(
          "--stream_max_vehicles=", stream_max_vehicles, " needs --max_message_bytes of at least ",
          needed, " (a frame's packed answer takes ", api::kPackedPredictionRowBytes,
          " bytes per vehicle), not ", max_message_bytes,
          "; raise it, lower --stream_max_vehicles to at most ", fit,
          ", or turn streaming off with --stream_max_streams=0"));
    }
  }
  if (send_timeout <= absl::ZeroDuration() || send_timeout > absl::Hours(1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("--send_timeout must be more than 0 and at most 1h, got ",
                     absl::FormatDuration(send_timeout)));
  }
  if (stream_forget_after <= absl::ZeroDuration() || stream_forget_after > absl::Hours(1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("--stream_forget_after must be more than 0 and at most 1h, got ",
                     absl::FormatDuration(stream_forget_after)));
  }
  if (tls_cert.empty() != tls_key.empty()) {
    return absl::InvalidArgumentError(absl::StrCat("TLS needs both --tls_cert and --tls_key (got ",
                                                   tls_cert.empty() ? "--tls_key" : "--tls_cert",
                                                   " alone)"));
  }
  if (!tls_client_ca.empty() && tls_cert.empty()) {
    return absl::InvalidArgumentError("--tls_client_ca needs --tls_cert and --tls_key");
  }
  if (!tls_cert.empty()) {
    for (const absl::Status& s :
         {CheckPem("tls_cert", tls_cert), CheckPem("tls_key", tls_key),
          tls_client_ca.empty() ? absl::OkStatus() : CheckPem("tls_client_ca", tls_client_ca)}) {
      if (!s.ok()) return s;
    }
  }
  if (!bearer_token.empty() && !auth_token_file.empty()) {
    return absl::InvalidArgumentError("set the bearer token or --auth_token_file, not both");
  }
  for (char c : bearer_token) {
    if (!absl::ascii_isgraph(static_cast<unsigned char>(c))) {
      return absl::InvalidArgumentError(
          "the bearer token (--auth_token_file) may hold only printable characters without "
          "spaces");
    }
  }
  return absl::OkStatus();
}

// Turns health SERVING while the default model serves and not draining; logs and counts every
// load and refusal. Called from the watcher thread on every load, and from Start and Shutdown.
class Server::HealthAndLog : public ReloadListener {
 public:
  explicit HealthAndLog(Metrics* metrics) : metrics_(metrics) {}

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
              {"precision", std::string(PrecisionName(model.model.precision))},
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
    // For liveness probes: an answer at all means the server's RPC path works.
    health->SetServingStatus("liveness", !draining_.load());
    metrics_->SetServing(serving);
  }

  Metrics* const metrics_;
  std::atomic<ModelRegistry*> registry_{nullptr};
  std::atomic<grpc::HealthCheckServiceInterface*> health_{nullptr};
  std::atomic<bool> draining_{false};
};

Server::Server(Options options) : options_(std::move(options)) {}

Server::~Server() {
  Shutdown();
  Wait();
}

absl::StatusOr<std::unique_ptr<Server>> Server::Start(Options options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  std::unique_ptr<Server> server(new Server(std::move(options)));
  // On failure the destructor takes down whatever had started.
  if (absl::Status s = server->Serve(); !s.ok()) return s;
  server->serving_ = true;
  return server;
}

absl::Status Server::Serve() {
  metrics_ = std::make_unique<Metrics>();
  health_ = std::make_unique<HealthAndLog>(metrics_.get());
  ModelRegistry::Options registry_options;
  registry_options.settle = options_.reload_settle;
  registry_options.max_file_bytes = options_.max_weights_bytes;
  registry_ = std::make_unique<ModelRegistry>(registry_options, health_.get());
  for (const Model& m : options_.models) {
    if (absl::Status s = registry_->Add(m.name, m.path, m.precision); !s.ok()) {
      if (absl::IsFailedPrecondition(s)) {
        return absl::FailedPreconditionError(absl::StrCat("--model_precision: ", s.message()));
      }
      return absl::InvalidArgumentError(absl::StrCat("--model: ", s.message()));
    }
  }
  if (!options_.default_model.empty()) {
    if (absl::Status s = registry_->SetDefault(options_.default_model); !s.ok()) {
      return absl::InvalidArgumentError(absl::StrCat("--default_model: ", s.message()));
    }
  }
  registry_->Poll(/*ignore_settle=*/true);  // the first load, before the port opens
  if (!options_.auth_token_file.empty()) {
    absl::StatusOr<std::unique_ptr<TokenCheck>> token =
        TokenCheck::FromFile(options_.auth_token_file, options_.reload_settle);
    if (!token.ok()) return token.status();
    token_ = *std::move(token);
  } else if (!options_.bearer_token.empty()) {
    token_ = std::make_unique<TokenCheck>(std::vector<std::string>{options_.bearer_token});
  }

  workers_ = options_.workers > 0 ? options_.workers : UsableCpus();
  InferenceQueue::Options queue_options;
  queue_options.workers = workers_;
  queue_options.max_batch = options_.max_batch;
  queue_options.max_delay = options_.max_delay;
  queue_options.max_queued_scenes = options_.max_queued_scenes;
  queue_options.inline_when_idle = options_.inline_when_idle;
  Metrics* metrics = metrics_.get();
  metrics->SetQueueCapacity(static_cast<double>(options_.max_queued_scenes));
  queue_ = std::make_unique<InferenceQueue>(
      queue_options, [metrics](int scenes) { metrics->RecordBatch(scenes); },
      [metrics](int64_t queued) { metrics->SetQueuedScenes(static_cast<double>(queued)); });

  PredictionService::Options service_options;
  service_options.max_batch_scenes = options_.max_batch_scenes;
  service_options.max_concurrent_calls = options_.max_concurrent_calls;
  service_options.delivery.max_undelivered_per_connection = options_.max_undelivered_per_connection;
  service_options.delivery.send_timeout = options_.send_timeout;
  service_options.token = token_.get();
  service_ =
      std::make_unique<PredictionService>(registry_.get(), queue_.get(), metrics, service_options);
  StreamService::Options stream_options;
  stream_options.max_streams = options_.stream_max_streams;
  stream_options.tracks.max_vehicles = options_.stream_max_vehicles;
  stream_options.tracks.max_tracked = options_.stream_max_vehicles * 4;
  stream_options.tracks.forget_after_us = absl::ToInt64Microseconds(options_.stream_forget_after);
  stream_options.token = token_.get();
  stream_options.max_result_bytes = options_.max_message_bytes;
  stream_service_ = std::make_unique<StreamService>(registry_.get(), queue_.get(), metrics,
                                                    std::move(stream_options));

  std::shared_ptr<grpc::ServerCredentials> credentials = grpc::InsecureServerCredentials();
  if (!options_.tls_cert.empty()) {
    grpc::SslServerCredentialsOptions ssl(GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE);
    ssl.pem_key_cert_pairs.push_back({options_.tls_key, options_.tls_cert});
    if (!options_.tls_client_ca.empty()) {
      ssl.pem_root_certs = options_.tls_client_ca;
      ssl.client_certificate_request = GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY;
    }
    credentials = grpc::SslServerCredentials(ssl);
  }
  static std::once_flag grpc_plugins;
  std::call_once(grpc_plugins, [] {
    InstallProtobufLogHandler();
    grpc::EnableDefaultHealthCheckService(true);
    grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  });
  grpc::ServerBuilder builder;
  // gRPC sets SO_REUSEPORT by default, so a second server on a taken port would start and the
  // kernel would split the connections between the two.
  builder.AddChannelArgument(GRPC_ARG_ALLOW_REUSEPORT, 0);
  // A compressed request would be inflated before the message size limit applies (a 1 MB gzip
  // body can become 1 GB), so the server accepts identity-encoded messages only.
  builder.SetCompressionAlgorithmSupportStatus(GRPC_COMPRESS_DEFLATE, false);
  builder.SetCompressionAlgorithmSupportStatus(GRPC_COMPRESS_GZIP, false);
  AddResourceBounds(options_, &builder);
  if (IsUnixAddress(options_.address)) {
    if (std::string why = WhyCannotListen(options_.address); !why.empty()) {
      return absl::UnavailableError(absl::StrCat("cannot listen on ", options_.address, ": ", why));
    }
  }
  builder.AddListeningPort(options_.address, credentials, &port_);
  builder.SetMaxReceiveMessageSize(options_.max_message_bytes);
  builder.SetMaxSendMessageSize(options_.max_message_bytes);
  builder.RegisterService(service_.get());
  builder.RegisterService(stream_service_.get());
  grpc_server_ = builder.BuildAndStart();
  if (grpc_server_ == nullptr || port_ == 0) {
    grpc_server_.reset();
    std::string why = WhyCannotListen(options_.address);
    if (why.empty()) {
      why = options_.tls_cert.empty()
                ? "gRPC refused it (its log above says why)"
                : "the port is free, so gRPC refused the TLS certificate or key (its log above "
                  "says why)";
    }
    return absl::UnavailableError(absl::StrCat("cannot listen on ", options_.address, ": ", why));
  }
  health_->Attach(registry_.get(), grpc_server_->GetHealthCheckService());
  listener_hook_ = AddListenerFailureHook([this] {
    LogEvent("listener_failed",
             {{"address", options_.address},
              {"error", "gRPC stopped accepting connections: out of file descriptors"}});
    if (options_.on_listener_failed) options_.on_listener_failed();
  });

  if (!options_.metrics_address.empty()) {
    try {
      // civetweb's defaults (2 threads, 30 s read timeout) let two idle connections block every
      // scrape for half a minute: more threads, and a connection that sends no request within
      // 3 s is closed.
      exposer_ = std::make_unique<prometheus::Exposer>(
          std::vector<std::string>{"listening_ports", options_.metrics_address, "num_threads", "8",
                                   "request_timeout_ms", "3000"});
    } catch (const std::exception& e) {
      // civetweb only says "null context when constructing CivetServer".
      std::string why = WhyCannotListen(options_.metrics_address);
      if (why.empty()) why = e.what();
      return absl::UnavailableError(
          absl::StrCat("cannot serve metrics on ", options_.metrics_address, ": ", why));
    }
    exposer_->RegisterCollectable(metrics_->registry());
    const std::vector<int> ports = exposer_->GetListeningPorts();
    if (!ports.empty()) metrics_port_ = ports.front();
  }

  std::function<void(bool)> reload_token;
  if (token_ != nullptr) {
    reload_token = [token = token_.get()](bool ignore_settle) { token->Reload(ignore_settle); };
  }
  watcher_ = std::make_unique<ModelWatcher>(registry_.get(), options_.reload_interval,
                                            std::move(reload_token));
  if (!options_.port_file.empty()) {
    if (absl::Status s = WritePortFile(options_.port_file, port_, metrics_port_); !s.ok()) {
      return s;
    }
  }
  std::vector<std::string> models;
  for (const ModelStatus& s : registry_->List()) models.push_back(s.name);
  LogEvent("serving", {{"address", options_.address},
                       {"port", absl::StrCat(port_)},
                       {"metrics_port", absl::StrCat(metrics_port_)},
                       {"models", absl::StrJoin(models, ",")},
                       {"default_model", registry_->default_name()},
                       {"tls", options_.tls_cert.empty()        ? "off"
                               : options_.tls_client_ca.empty() ? "tls"
                                                                : "mtls"},
                       {"auth", token_ == nullptr ? "off" : "bearer"},
                       {"workers", absl::StrCat(workers_)},
                       {"max_batch", absl::StrCat(options_.max_batch)},
                       {"max_delay", absl::FormatDuration(options_.max_delay)}});
  return absl::OkStatus();
}

void Server::TriggerReload() {
  if (watcher_ != nullptr) watcher_->TriggerNow();
}

void Server::Shutdown() {
  {
    std::lock_guard<std::mutex> lock(shutdown_mu_);
    if (shutting_down_) return;
    shutting_down_ = true;
  }
  // A Server whose Start failed is taken down without the drain's log lines.
  if (serving_) {
    LogEvent("drain_started",
             {{"in_flight", absl::StrCat(service_->calls_started() - service_->calls_finished())},
              {"streams_open", absl::StrCat(stream_service_->open_streams())},
              {"drain_delay", absl::FormatDuration(options_.drain_delay)},
              {"grace_period", absl::FormatDuration(options_.grace_period)}});
  }
  if (listener_hook_ != 0) RemoveListenerFailureHook(listener_hook_);
  if (health_ != nullptr) health_->Drain();
  // Whoever routes calls here learns of the drain from health; until it has, calls still come
  // and closing the port now would fail them.
  if (serving_ && options_.drain_delay > absl::ZeroDuration()) absl::SleepFor(options_.drain_delay);
  int unary_cut = 0;
  if (grpc_server_ != nullptr) {
    const absl::Time grace_end = absl::Now() + options_.grace_period;
    // Streams never finish by themselves: they are told to end before gRPC stops accepting.
    if (stream_service_ != nullptr) stream_service_->Drain(grace_end);
    // grpc::Server::Shutdown stops accepting at once and waits for the calls in flight; at its
    // deadline it cancels what is left, which clients see as CANCELLED. The unary calls are
    // answered UNAVAILABLE (which clients retry) at grace_end instead, and streams are ended so
    // shortly before it, so gRPC's own deadline comes a little later and cuts nothing.
    std::thread grpc_shutdown([this, grace_end] {
      grpc_server_->Shutdown(absl::ToChronoTime(grace_end + kCancelAfterGrace));
    });
    unary_cut = service_->Drain(grace_end);
    grpc_shutdown.join();
  }
  if (watcher_ != nullptr) watcher_->Stop();
  if (queue_ != nullptr) queue_->Stop();
  // civetweb takes up to a second or two to stop; a restart right after the drained line must
  // find the port free.
  exposer_.reset();
  if (serving_) {
    const StreamService::DrainCounts streams = stream_service_->drain_counts();
    LogEvent("drained", {{"calls_started", absl::StrCat(service_->calls_started())},
                         {"calls_finished", absl::StrCat(service_->calls_finished())},
                         {"calls_cut", absl::StrCat(unary_cut)},
                         {"streams_open_at_drain", absl::StrCat(streams.open_at_start)},
                         {"streams_refused_in_drain", absl::StrCat(streams.refused)},
                         {"streams_ended_in_drain", absl::StrCat(streams.ended)}});
  }
  {
    std::lock_guard<std::mutex> lock(shutdown_mu_);
    shut_down_ = true;
  }
  shut_down_cv_.notify_all();
}

std::string Server::MetricsText() const { return metrics_->Text(); }

void Server::Wait() {
  std::unique_lock<std::mutex> lock(shutdown_mu_);
  shut_down_cv_.wait(lock, [this] { return shut_down_; });
}

}  // namespace trajpred::server
