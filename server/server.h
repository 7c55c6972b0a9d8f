// A whole trajpred server in one object: the named models (watched on disk and hot-swapped), the
// inference queue, trajpred.v1.TrajectoryPredictor and trajpred.v1.SceneStream on one gRPC port
// with health and reflection, and Prometheus metrics on another (docs/API.md,
// docs/OPERATIONS.md). trajpred-server is this plus its flags and signals; tests and benchmarks
// start one in-process.
//
//   Server::Options options;
//   options.models = {{"cnn_lstm", "models/cnn_lstm_us101.safetensors"}};
//   absl::StatusOr<std::unique_ptr<Server>> server = Server::Start(options);
//   ...
//   (*server)->Shutdown();
//
// Thread-safe.
#ifndef TRAJPRED_SERVER_SERVER_H_
#define TRAJPRED_SERVER_SERVER_H_

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "model/kernels/isa.h"

namespace grpc {
class Server;
}
namespace prometheus {
class Exposer;
}

namespace trajpred::server {

class InferenceQueue;
class Metrics;
class ModelRegistry;
class ModelWatcher;
class PredictionService;
class StreamService;
class TokenCheck;

class Server {
 public:
  // One weights file to serve under a name.
  struct Model {
    std::string name;
    // A safetensors weights file (docs/MODEL.md). A symlink is followed, and its target watched.
    std::string path;
    // The arithmetic every version of it is served in (--model_precision; model/kernels/isa.h).
    // bf16 needs a CPU with AVX512_BF16: elsewhere Start fails, naming the model, rather than
    // serving other answers than asked for.
    Precision precision = Precision::kFp32;
  };

  // Every field is named after the trajpred-server flag that sets it (bearer_token, which no flag
  // sets, after --auth_token_file; the flags of the TLS fields name files), and Validate() names
  // that flag ("--max_batch must be …"). The ranges below are what Validate() accepts.
  struct Options {
    // The models to serve, in order; at least one, names unique and non-empty. A model whose
    // file is missing or refused at start is listed but UNAVAILABLE until a good file appears.
    std::vector<Model> models;

    // The model a request without a model name gets. Empty: the first of `models`.
    std::string default_model;

    // HOST:PORT for gRPC; port 0 picks a free port (see port()).
    std::string address = "127.0.0.1:50051";

    // HOST:PORT for Prometheus /metrics over HTTP; port 0 picks a free port (see
    // metrics_port()). Empty: no metrics endpoint.
    std::string metrics_address = "127.0.0.1:9464";

    // How often every weights file is checked for a change, 0–24 h. Zero: only on
    // TriggerReload().
    absl::Duration reload_interval = absl::Seconds(1);

    // A weights file modified less than this long ago is left for the next check, as it may be
    // half-written, 0–1 min. TriggerReload() does not wait.
    absl::Duration reload_settle = absl::Milliseconds(100);

    // Largest weights file read, 1 KiB – 16 GiB (bytes); a larger one is refused unread, as
    // is a path that is not a regular file.
    int64_t max_weights_bytes = int64_t{256} << 20;

    // Inference threads, 0–256. Zero: one per core this process may use (its CPU affinity and
    // cgroup CPU quota, i.e. a container's CPU limit, rounded up).
    int workers = 0;

    // Most scenes one forward pass takes when concurrent Predict calls are batched, 1–65536.
    int max_batch = 64;

    // Longest a Predict waits for others to batch with, 0–1 s. Zero: never waits.
    absl::Duration max_delay = absl::ZeroDuration();

    // True: a Predict that finds no forward pass running and nothing queued is computed on the
    // gRPC thread that received it (no thread hand-off). False: always on the workers.
    bool inline_when_idle = true;

    // Scenes waiting for a worker beyond which calls get RESOURCE_EXHAUSTED, 1–16777216.
    int max_queued_scenes = 16384;

    // Most scenes one BatchPredict may carry, 1–65536.
    int max_batch_scenes = 4096;

    // Largest request or response message, 1 KiB – 2 GiB-1 (bytes).
    int max_message_bytes = 16 << 20;

    // How long Shutdown() lets calls in flight finish, 0–1 h; the unary calls still running
    // then are answered UNAVAILABLE (and open streams are cancelled).
    absl::Duration grace_period = absl::Seconds(10);

    // How long Shutdown() keeps answering every call as usual while health reports NOT_SERVING,
    // 0–1 h, before the port closes and the grace period starts: the time load balancers and
    // Kubernetes endpoints take to see the NOT_SERVING and send new calls elsewhere.
    absl::Duration drain_delay = absl::ZeroDuration();

    // Resource bounds (docs/OPERATIONS.md, "Resource bounds").
    // Unary calls in flight (received, not yet answered) beyond which a call gets
    // RESOURCE_EXHAUSTED, 1–1048576.
    int max_concurrent_calls = 4096;
    // Answers one connection may leave unread (computed, but not sent: its client's HTTP/2
    // window is closed) before its new calls get RESOURCE_EXHAUSTED, 1–1048576; other
    // connections are served meanwhile.
    int max_undelivered_per_connection = 64;
    // How long an answer may wait to be sent before its call is cancelled (counted in
    // trajpred_calls_send_timeouts_total), more than 0 and at most 1 h.
    absl::Duration send_timeout = absl::Seconds(30);
    // HTTP/2 streams (calls) one connection may have open; a client beyond it waits on its own
    // side. 1–1048576.
    int max_concurrent_streams = 256;
    // gRPC's memory quota (grpc::ResourceQuota) over all connections and calls, 16 MiB – 1 TiB
    // (bytes); under pressure gRPC shrinks its buffers and then refuses or closes calls.
    int64_t grpc_memory_bytes = int64_t{1} << 30;
    // The quota's cap on gRPC's threads (those serving synchronous services: reflection),
    // 8–65536.
    int grpc_max_threads = 256;
    // A client's keepalive pings closer together than this while no call is open are strikes,
    // 1 s – 24 h; after keepalive_max_ping_strikes (1–100) strikes the connection is closed
    // (GOAWAY "too_many_pings").
    absl::Duration keepalive_min_ping_interval = absl::Minutes(1);
    int keepalive_max_ping_strikes = 2;
    // A connection with no call open for this long is closed (GOAWAY; a client reconnects when
    // it next calls), so abandoned connections give their file descriptors back, 0–24 h
    // (0: never).
    absl::Duration max_connection_idle = absl::Minutes(5);

    // TLS, as PEM text (the contents, not file names: trajpred-server reads the files its flags
    // name). tls_cert (the chain) and tls_key together serve TLS instead of plaintext;
    // tls_client_ca, with them, also requires client certificates signed by it (mTLS).
    std::string tls_cert;
    std::string tls_key;
    std::string tls_client_ca;

    // Non-empty: every trajpred.v1 call must carry "authorization: Bearer <token>" (health and
    // reflection stay open), with a token of this file (server/token_check.h: one per line),
    // re-read on every reload check (reload_interval, TriggerReload) so that a rotated or
    // revoked token takes effect without a restart. Start fails if the file holds no valid
    // token; a later unusable version keeps the tokens in force (and is logged).
    std::string auth_token_file;
    // A fixed token instead of auth_token_file (for in-process servers; not both).
    std::string bearer_token;

    // Most concurrent SceneStream calls, 0–4096 (0: streaming refused).
    int stream_max_streams = 16;

    // Most vehicles one SceneStream frame may carry, 1–100000. With streaming on, the packed
    // answer to a frame of that many, every one predicted (api::PackedFrameResultBytes, with the
    // longest model name), must fit max_message_bytes; a larger answer is a frame error.
    int stream_max_vehicles = 1000;

    // A streamed vehicle not seen for this long is dropped from its stream's tracks, > 0 and
    // ≤ 1 h.
    absl::Duration stream_forget_after = absl::Seconds(1);

    // Called when gRPC stops accepting connections for want of file descriptors
    // (server/listener_watch.h), on a gRPC thread with its locks held: it must return at once.
    // trajpred-server's sends it SIGUSR1 to drain and exit 3. Empty: the failure is only logged.
    std::function<void()> on_listener_failed;

    // Non-empty: once serving, "<grpc port> <metrics port>\n" is written to this file (by
    // rename, so a reader never sees half of it), for scripts and tests.
    std::string port_file;

    // InvalidArgument naming the first option out of range, as its flag.
    absl::Status Validate() const;
  };

  // Validates `options`, loads the models (so the first requests find them), binds the gRPC
  // port (SO_REUSEPORT off: a port another process serves is an error, not shared), starts the
  // queue, the services, the watcher and metrics, and writes the port file. Every failure is a
  // Status naming what failed, e.g. "cannot listen on 127.0.0.1:50051: address already in use".
  static absl::StatusOr<std::unique_ptr<Server>> Start(Options options);

  ~Server();  // Shutdown(), and waits for it
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  // The bound ports (the chosen ones when the options said 0); metrics_port() is 0 without
  // metrics.
  int port() const { return port_; }
  int metrics_port() const { return metrics_port_; }

  // Checks every weights file now, taking them as complete (no settle wait): what an operator's
  // SIGHUP asks for. Returns at once; the check runs on the watcher's thread.
  void TriggerReload();

  // The drain: health turns NOT_SERVING, calls are answered as usual for drain_delay, then the
  // port stops accepting, unary calls arriving from now
  // on are answered UNAVAILABLE, calls in flight get up to grace_period to finish (then unary
  // calls are answered UNAVAILABLE and streams cancelled), the watcher stops and the workers
  // finish the queue, the metrics endpoint closes (so that a new server can bind its port at
  // once); logs "drained" with the calls started, finished and cut. Later calls return at once.
  void Shutdown();

  // Every metric in the Prometheus text format, as the endpoint serves them; also after
  // Shutdown().
  std::string MetricsText() const;

  // Blocks until Shutdown() (from another thread) has finished.
  void Wait();

 private:
  class HealthAndLog;
  explicit Server(Options options);
  absl::Status Serve();  // the part of Start after the options are checked

  const Options options_;
  // Declared in the order they are built; destroyed in reverse, after Stop().
  std::unique_ptr<Metrics> metrics_;
  std::unique_ptr<HealthAndLog> health_;
  std::unique_ptr<ModelRegistry> registry_;
  std::unique_ptr<TokenCheck> token_;  // null: no token required
  std::unique_ptr<InferenceQueue> queue_;
  std::unique_ptr<PredictionService> service_;
  std::unique_ptr<StreamService> stream_service_;
  std::unique_ptr<grpc::Server> grpc_server_;
  std::unique_ptr<prometheus::Exposer> exposer_;
  std::unique_ptr<ModelWatcher> watcher_;
  int port_ = 0;
  int metrics_port_ = 0;
  int workers_ = 0;
  int listener_hook_ = 0;  // AddListenerFailureHook's id, 0 before Serve registers it

  bool serving_ = false;  // Start succeeded; set before the Server is handed out
  // std::mutex rather than absl::Mutex: Debian's Abseil is not built for TSan.
  std::mutex shutdown_mu_;
  std::condition_variable shut_down_cv_;
  bool shutting_down_ = false;  // guarded by shutdown_mu_
  bool shut_down_ = false;      // guarded by shutdown_mu_
};

}  // namespace trajpred::server

#endif  // TRAJPRED_SERVER_SERVER_H_
