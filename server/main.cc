// trajpred-server: serves named trajectory models over gRPC (trajpred.v1.TrajectoryPredictor and
// trajpred.v1.SceneStream), hot-reloading their weights files, with health, reflection and
// Prometheus metrics. The flags fill Server::Options; this file adds only signals.
#include <signal.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/container/flat_hash_set.h"
#include "absl/flags/flag.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "model/kernels/isa.h"
#include "server/event_log.h"
#include "server/server.h"
#include "util/flags.h"

namespace {

const trajpred::server::Server::Options& Defaults() {
  static const auto* const kDefaults = new trajpred::server::Server::Options();
  return *kDefaults;
}

}  // namespace

// The default model is the one with the lowest held-out 5 s RMSE in the vehicle k-fold
// cross-validation of every vehicle in docs/RESULTS.md: the CNN-LSTM pre-trained on simulated
// corridors and fine-tuned on the chunk; beside it the best ego-only LSTM.
ABSL_FLAG(std::vector<std::string>, model,
          std::vector<std::string>({"cnn_lstm=models/cnn_lstm_sumo_finetuned_us101.safetensors",
                                    "vanilla_lstm=models/vanilla_lstm_empty_slots_us101.safetensors"}),
          "NAME=PATH,...: serve the safetensors weights at PATH as model NAME, in this order (a "
          "symlink is followed and watched)");
ABSL_FLAG(std::vector<std::string>, model_precision, {},
          "NAME=PRECISION,...: serve --model NAME in PRECISION, fp32 (the default) or bf16 "
          "(weights and products' inputs in bfloat16, sums in fp32; needs a CPU with "
          "AVX512_BF16, else the server does not start)");
ABSL_FLAG(std::string, default_model, "",
          "the model a request without a model name gets (empty: the first of --model)");
ABSL_FLAG(std::string, address, Defaults().address,
          "HOST:PORT to serve gRPC on (port 0 picks a free port), or unix:PATH for a Unix "
          "domain socket");
ABSL_FLAG(std::string, metrics_address, Defaults().metrics_address,
          "HOST:PORT for Prometheus /metrics over HTTP; empty turns it off");
ABSL_FLAG(absl::Duration, reload_interval, Defaults().reload_interval,
          "how often the weights files are checked, 0-24h; 0: only on SIGHUP");
ABSL_FLAG(absl::Duration, reload_settle, Defaults().reload_settle,
          "a weights file modified less than this long ago is left for the next check (it may be "
          "half-written), 0-1m; SIGHUP does not wait");
ABSL_FLAG(int64_t, max_weights_bytes, Defaults().max_weights_bytes,
          "largest weights file read, in bytes, 1024-17179869184; a larger file (or one that is "
          "not a regular file) is refused unread");
ABSL_FLAG(
    int32_t, workers, Defaults().workers,
    "inference threads, 0-256; 0: one per usable core (CPU affinity and the cgroup CPU quota, "
    "e.g. a container's CPU limit, rounded up)");
ABSL_FLAG(int32_t, max_batch, Defaults().max_batch,
          "most scenes one forward pass takes when batching concurrent Predict calls, 1-65536");
ABSL_FLAG(absl::Duration, max_delay, Defaults().max_delay,
          "longest a Predict waits for others to batch with, 0-1s; 0: never waits");
ABSL_FLAG(bool, inline_when_idle, Defaults().inline_when_idle,
          "a Predict that finds the server idle is computed on the gRPC thread that received it "
          "(no thread hand-off); --inline_when_idle=false: always via the workers");
ABSL_FLAG(int32_t, max_queued_scenes, Defaults().max_queued_scenes,
          "scenes waiting for a worker beyond which calls get RESOURCE_EXHAUSTED, 1-16777216");
ABSL_FLAG(int32_t, max_batch_scenes, Defaults().max_batch_scenes,
          "most scenes one BatchPredict may carry, 1-65536");
ABSL_FLAG(int32_t, max_message_bytes, Defaults().max_message_bytes,
          "largest request or response message in bytes, 1024-2147483647");
ABSL_FLAG(absl::Duration, grace_period, Defaults().grace_period,
          "how long SIGTERM/SIGINT lets calls in flight finish, 0-1h; unary calls still running "
          "then get UNAVAILABLE, streams are cancelled");
ABSL_FLAG(absl::Duration, drain_delay, Defaults().drain_delay,
          "after SIGTERM/SIGINT, how long calls are still answered as usual while health reports "
          "NOT_SERVING (so load balancers move away first), 0-1h; the grace period follows");
ABSL_FLAG(int32_t, max_concurrent_calls, Defaults().max_concurrent_calls,
          "unary calls in flight (received, not yet answered) beyond which calls get "
          "RESOURCE_EXHAUSTED, 1-1048576");
ABSL_FLAG(int32_t, max_undelivered_per_connection, Defaults().max_undelivered_per_connection,
          "answers one connection may leave unread (its client's HTTP/2 window closed) before its "
          "new calls get RESOURCE_EXHAUSTED, 1-1048576");
ABSL_FLAG(absl::Duration, send_timeout, Defaults().send_timeout,
          "how long an answer may wait to be sent before its call is cancelled, more than 0 and "
          "at most 1h");
ABSL_FLAG(int32_t, max_concurrent_streams, Defaults().max_concurrent_streams,
          "calls one connection may have open at once (HTTP/2 streams), 1-1048576");
ABSL_FLAG(int64_t, grpc_memory_bytes, Defaults().grpc_memory_bytes,
          "gRPC's memory quota over all connections and calls, in bytes, 16777216-1099511627776");
ABSL_FLAG(int32_t, grpc_max_threads, Defaults().grpc_max_threads,
          "the gRPC memory quota's cap on gRPC's own threads, 8-65536");
ABSL_FLAG(absl::Duration, keepalive_min_ping_interval, Defaults().keepalive_min_ping_interval,
          "a client's pings closer than this with no call open are strikes, 1s-24h");
ABSL_FLAG(int32_t, keepalive_max_ping_strikes, Defaults().keepalive_max_ping_strikes,
          "strikes after which a connection is closed (GOAWAY too_many_pings), 1-100");
ABSL_FLAG(absl::Duration, max_connection_idle, Defaults().max_connection_idle,
          "a connection with no call open this long is closed, 0-24h; 0: never");
ABSL_FLAG(std::string, log_format, "text", "text or json (one line per event on stderr)");
ABSL_FLAG(std::string, tls_cert, "", "PEM certificate chain file: serve TLS instead of plaintext");
ABSL_FLAG(std::string, tls_key, "", "PEM private key file of --tls_cert");
ABSL_FLAG(std::string, tls_client_ca, "",
          "PEM CA bundle file: require and verify client certificates (mTLS)");
ABSL_FLAG(std::string, auth_token_file, "",
          "file holding the bearer tokens, one per line, of which every call must present one "
          "('authorization: Bearer <token>'; health and reflection stay open); re-read on SIGHUP "
          "and every --reload_interval, so a rotation needs no restart");
ABSL_FLAG(int32_t, stream_max_streams, Defaults().stream_max_streams,
          "most concurrent SceneStream calls, 0-4096");
ABSL_FLAG(int32_t, stream_max_vehicles, Defaults().stream_max_vehicles,
          "most vehicles one SceneStream frame may carry, 1-100000; the packed answer to a frame "
          "of that many (206 bytes a vehicle) must fit --max_message_bytes");
ABSL_FLAG(absl::Duration, stream_forget_after, Defaults().stream_forget_after,
          "a streamed vehicle not seen for this long is dropped, more than 0 and at most 1h");
ABSL_FLAG(std::string, port_file, "",
          "write '<grpc port> <metrics port>' here once serving (for scripts and tests)");

namespace trajpred::server {
namespace {

constexpr char kProgram[] = "trajpred-server";
constexpr char kUsage[] =
    "usage: trajpred-server [flags]\n"
    "Serves trajpred.v1.TrajectoryPredictor and trajpred.v1.SceneStream (docs/API.md); operations\n"
    "in docs/OPERATIONS.md. SIGHUP re-checks the weights files and the token file now;\n"
    "SIGTERM/SIGINT drain and exit 0. Exit 2: the command line is wrong; exit 1: the server\n"
    "could not start; exit 3: gRPC stopped accepting connections (out of file descriptors), so\n"
    "the server drained for a restart.";

// The flags as Server::Options, or the usage error; the files flags name are read by
// ReadFlagFiles.
absl::StatusOr<Server::Options> OptionsFromFlags() {
  Server::Options o;
  for (const std::string& spec : absl::GetFlag(FLAGS_model)) {
    const size_t eq = spec.find('=');
    if (eq == std::string::npos) {
      return absl::InvalidArgumentError(
          absl::StrCat("--model entry '", spec, "' is not NAME=PATH"));
    }
    o.models.push_back({spec.substr(0, eq), spec.substr(eq + 1)});
  }
  absl::flat_hash_set<std::string> given;
  for (const std::string& spec : absl::GetFlag(FLAGS_model_precision)) {
    const size_t eq = spec.find('=');
    if (eq == std::string::npos) {
      return absl::InvalidArgumentError(
          absl::StrCat("--model_precision entry '", spec, "' is not NAME=PRECISION"));
    }
    const std::string name = spec.substr(0, eq);
    absl::StatusOr<Precision> precision = ParsePrecision(spec.substr(eq + 1));
    if (!precision.ok()) {
      return absl::InvalidArgumentError(
          absl::StrCat("--model_precision entry '", spec, "': ", precision.status().message()));
    }
    if (!given.insert(name).second) {
      return absl::InvalidArgumentError(absl::StrCat("--model_precision names '", name, "' twice"));
    }
    auto it = std::find_if(o.models.begin(), o.models.end(),
                           [&](const Server::Model& m) { return m.name == name; });
    if (it == o.models.end()) {
      return absl::InvalidArgumentError(absl::StrCat("--model_precision names '", name,
                                                     "', which is not one of the --model names"));
    }
    it->precision = *precision;
  }
  o.default_model = absl::GetFlag(FLAGS_default_model);
  o.address = absl::GetFlag(FLAGS_address);
  o.metrics_address = absl::GetFlag(FLAGS_metrics_address);
  o.reload_interval = absl::GetFlag(FLAGS_reload_interval);
  o.reload_settle = absl::GetFlag(FLAGS_reload_settle);
  o.max_weights_bytes = absl::GetFlag(FLAGS_max_weights_bytes);
  o.workers = absl::GetFlag(FLAGS_workers);
  o.max_batch = absl::GetFlag(FLAGS_max_batch);
  o.max_delay = absl::GetFlag(FLAGS_max_delay);
  o.inline_when_idle = absl::GetFlag(FLAGS_inline_when_idle);
  o.max_queued_scenes = absl::GetFlag(FLAGS_max_queued_scenes);
  o.max_batch_scenes = absl::GetFlag(FLAGS_max_batch_scenes);
  o.max_message_bytes = absl::GetFlag(FLAGS_max_message_bytes);
  o.grace_period = absl::GetFlag(FLAGS_grace_period);
  o.drain_delay = absl::GetFlag(FLAGS_drain_delay);
  o.max_concurrent_calls = absl::GetFlag(FLAGS_max_concurrent_calls);
  o.max_undelivered_per_connection = absl::GetFlag(FLAGS_max_undelivered_per_connection);
  o.send_timeout = absl::GetFlag(FLAGS_send_timeout);
  o.max_concurrent_streams = absl::GetFlag(FLAGS_max_concurrent_streams);
  o.grpc_memory_bytes = absl::GetFlag(FLAGS_grpc_memory_bytes);
  o.grpc_max_threads = absl::GetFlag(FLAGS_grpc_max_threads);
  o.keepalive_min_ping_interval = absl::GetFlag(FLAGS_keepalive_min_ping_interval);
  o.keepalive_max_ping_strikes = absl::GetFlag(FLAGS_keepalive_max_ping_strikes);
  o.max_connection_idle = absl::GetFlag(FLAGS_max_connection_idle);
  o.stream_max_streams = absl::GetFlag(FLAGS_stream_max_streams);
  o.stream_max_vehicles = absl::GetFlag(FLAGS_stream_max_vehicles);
  o.stream_forget_after = absl::GetFlag(FLAGS_stream_forget_after);
  o.port_file = absl::GetFlag(FLAGS_port_file);
  o.auth_token_file = absl::GetFlag(FLAGS_auth_token_file);
  return o;
}

// Fills the options that come from files (TLS; the server reads the token file itself, to reload
// it).
absl::Status ReadFlagFiles(Server::Options* o) {
  struct Pem {
    const char* flag;
    const absl::Flag<std::string>* path;
    std::string* out;
  };
  for (const Pem& pem :
       {Pem{"tls_cert", &FLAGS_tls_cert, &o->tls_cert}, Pem{"tls_key", &FLAGS_tls_key, &o->tls_key},
        Pem{"tls_client_ca", &FLAGS_tls_client_ca, &o->tls_client_ca}}) {
    const std::string path = absl::GetFlag(*pem.path);
    if (path.empty()) continue;
    absl::StatusOr<std::string> text = ReadFlagFile(pem.flag, path);
    if (!text.ok()) return text.status();
    // Empty would read as "no TLS" and serve plaintext.
    if (text->empty()) {
      return absl::InvalidArgumentError(absl::StrCat("--", pem.flag, " ", path, " is empty"));
    }
    *pem.out = *std::move(text);
  }
  return absl::OkStatus();
}

// Every connection is a file descriptor, and gRPC 1.51 stops accepting for good after an
// accept() that fails with EMFILE (it logs "Failed accept4: Too many open files"; connections
// already open go on), so the soft limit is raised to the hard one, which the kernel allows
// without privileges.
void RaiseFileDescriptorLimit() {
  rlimit limit{};
  if (getrlimit(RLIMIT_NOFILE, &limit) != 0) return;
  const rlim_t before = limit.rlim_cur;
  if (limit.rlim_cur < limit.rlim_max) {
    limit.rlim_cur = limit.rlim_max;
    if (setrlimit(RLIMIT_NOFILE, &limit) != 0) limit.rlim_cur = before;
  }
  auto text = [](rlim_t v) {
    return v == RLIM_INFINITY ? std::string("unlimited") : absl::StrCat(v);
  };
  LogEvent("fd_limit", {{"soft", text(limit.rlim_cur)},
                        {"hard", text(limit.rlim_max)},
                        {"soft_before", text(before)}});
}

int Run(int argc, char** argv) {
  // Debian's Abseil is built with its debug checks, so every Mutex lock (gRPC's too) records
  // lock-order edges in a global graph for deadlock detection: 5x the cost of a lock
  // (bench/mutex_bench).
  absl::SetMutexDeadlockDetectionMode(absl::OnDeadlockCycle::kIgnore);
  // Signals are taken by one thread with sigwait, so handlers never run on arbitrary threads.
  // They are blocked first of all, before gRPC (even creating credentials) starts threads, so
  // that every thread inherits the mask.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGHUP);
  sigaddset(&signals, SIGUSR1);  // sent by the server itself when its listener fails
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  const std::vector<std::string> positional = ParseFlagsOrExit(argc, argv, kProgram, kUsage);
  if (!positional.empty()) {
    return UsageError(kProgram,
                      absl::StrCat("takes no positional arguments, got '", positional.front(),
                                   "' (a bool flag takes its value after '=', e.g. "
                                   "--inline_when_idle=false)"));
  }
  const std::string log_format = absl::GetFlag(FLAGS_log_format);
  if (log_format != "text" && log_format != "json") {
    return UsageError(kProgram,
                      absl::StrCat("--log_format is text or json, got '", log_format, "'"));
  }
  SetLogJson(log_format == "json");
  absl::StatusOr<Server::Options> options = OptionsFromFlags();
  if (!options.ok()) return UsageError(kProgram, options.status().message());
  auto startup_failed = [](const absl::Status& s) {
    LogEvent("startup_failed", {{"error", std::string(s.message())}});
    return 1;
  };
  // A file that cannot be read is the environment's fault, not the command line's.
  if (absl::Status s = ReadFlagFiles(&*options); !s.ok()) return startup_failed(s);
  if (absl::Status s = options->Validate(); !s.ok()) return UsageError(kProgram, s.message());
  RaiseFileDescriptorLimit();
  options->on_listener_failed = [] { kill(getpid(), SIGUSR1); };
  absl::StatusOr<std::unique_ptr<Server>> server = Server::Start(*std::move(options));
  if (!server.ok()) return startup_failed(server.status());

  for (;;) {
    int sig = 0;
    if (sigwait(&signals, &sig) != 0) continue;
    if (sig == SIGHUP) {
      LogEvent("reload_requested", {{"signal", "SIGHUP"}});
      (*server)->TriggerReload();
      continue;
    }
    if (sig == SIGUSR1) {
      // New clients can no longer connect; a new process gets a new listener.
      LogEvent("shutdown_requested", {{"reason", "listener_failed"}, {"exit_code", "3"}});
      (*server)->Shutdown();
      return 3;
    }
    LogEvent("shutdown_requested", {{"signal", sig == SIGTERM ? "SIGTERM" : "SIGINT"}});
    break;
  }
  (*server)->Shutdown();
  return 0;
}

}  // namespace
}  // namespace trajpred::server

int main(int argc, char** argv) { return trajpred::server::Run(argc, argv); }
