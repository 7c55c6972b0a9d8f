// The Server in-process: started on free loopback ports and called through a real gRPC client;
// what its options refuse, what it refuses to share, what its metrics show while calls queue,
// and a Shutdown under load that answers every call it accepted.
#include "server/server.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <random>
#include <regex>
#include <string>
#include <thread>
#include <vector>

#include "client/generated_scenes.h"
#include "gmock/gmock.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "model/weights/sha256.h"
#include "tests/server/batch_load.h"
#include "tests/server/in_process_server.h"
#include "tests/server/server_process.h"
#include "tests/server/test_models.h"
#include "trajpred/v1/trajpred.grpc.pb.h"

namespace trajpred::testing {
namespace {

namespace v1 = trajpred::v1;
using server::Server;
using ::testing::HasSubstr;

class ServerTest : public InProcessServerTest {
 protected:
  // The value of an unlabelled metric line "NAME VALUE", or -1.
  static double Metric(const std::string& text, const std::string& name) {
    std::smatch m;
    if (!std::regex_search(text, m, std::regex("\n" + name + " ([0-9.e+-]+)"))) return -1;
    return std::atof(m[1].str().c_str());
  }
};

TEST_F(ServerTest, ValidateNamesTheFlagOfTheOptionOutOfRange) {
  struct Case {
    std::function<void(Server::Options&)> spoil;
    const char* message;
  };
  const std::vector<Case> cases = {
      {[](Server::Options& o) { o.models.clear(); }, "--model names no model"},
      {[](Server::Options& o) { o.models.push_back(o.models[0]); }, "--model names 'cnn' twice"},
      {[](Server::Options& o) { o.default_model = "fc"; },
       "--default_model 'fc' is not one of the --model names (cnn)"},
      {[](Server::Options& o) { o.address = "127.0.0.1:65536"; },
       "--address must be HOST:PORT with PORT in 0-65535"},
      {[](Server::Options& o) { o.address = "50051"; }, "got '50051'"},
      {[](Server::Options& o) { o.address = "::1:50051"; }, "--address must be HOST:PORT"},
      {[](Server::Options& o) { o.metrics_address = "localhost:-1"; }, "--metrics_address must"},
      {[](Server::Options& o) { o.address = "unix:"; }, "--address unix:PATH needs a PATH of 1 to"},
      {[](Server::Options& o) { o.address = "unix:/" + std::string(200, 'a'); },
       "got 201 in 'unix:/aaa"},
      {[](Server::Options& o) { o.metrics_address = "unix:/tmp/m.sock"; },
       "--metrics_address must be HOST:PORT"},
      {[](Server::Options& o) { o.max_batch = 0; },
       "--max_batch must be between 1 and 65536, got 0"},
      {[](Server::Options& o) { o.workers = 257; }, "--workers must be between 0 and 256"},
      {[](Server::Options& o) { o.max_batch_scenes = 1 << 20; }, "--max_batch_scenes must be"},
      {[](Server::Options& o) { o.max_message_bytes = 10; }, "--max_message_bytes must be"},
      {[](Server::Options& o) { o.stream_max_streams = -1; }, "--stream_max_streams must be"},
      {[](Server::Options& o) { o.reload_interval = absl::InfiniteDuration(); },
       "--reload_interval must be between 0 and 24h, got inf"},
      {[](Server::Options& o) { o.reload_settle = absl::Milliseconds(-1); },
       "--reload_settle must be between 0 and 1m, got -1ms"},
      {[](Server::Options& o) { o.max_delay = absl::Seconds(2); }, "--max_delay must be"},
      {[](Server::Options& o) { o.grace_period = -absl::InfiniteDuration(); },
       "--grace_period must be"},
      {[](Server::Options& o) { o.stream_forget_after = absl::ZeroDuration(); },
       "--stream_forget_after must be more than 0"},
      {[](Server::Options& o) { o.tls_cert = "-----BEGIN CERTIFICATE-----"; },
       "TLS needs both --tls_cert and --tls_key (got --tls_cert alone)"},
      {[](Server::Options& o) {
         o.tls_cert = "not pem";
         o.tls_key = "-----BEGIN PRIVATE KEY-----";
       },
       "--tls_cert holds no PEM block"},
      {[](Server::Options& o) { o.bearer_token = "two words"; }, "--auth_token_file"},
      {[](Server::Options& o) {
         o.bearer_token = "token";
         o.auth_token_file = "token.txt";
       },
       "set the bearer token or --auth_token_file, not both"},
      {[](Server::Options& o) { o.max_undelivered_per_connection = 0; },
       "--max_undelivered_per_connection must be between 1 and 1048576, got 0"},
      {[](Server::Options& o) { o.send_timeout = absl::ZeroDuration(); },
       "--send_timeout must be more than 0 and at most 1h, got 0"},
      {[](Server::Options& o) { o.max_concurrent_calls = 0; },
       "--max_concurrent_calls must be between 1 and 1048576, got 0"},
      {[](Server::Options& o) { o.max_concurrent_streams = 1 << 21; },
       "--max_concurrent_streams must be"},
      {[](Server::Options& o) { o.grpc_memory_bytes = 1 << 20; }, "--grpc_memory_bytes must be"},
      {[](Server::Options& o) { o.grpc_max_threads = 1; }, "--grpc_max_threads must be"},
      {[](Server::Options& o) { o.keepalive_min_ping_interval = absl::Milliseconds(10); },
       "--keepalive_min_ping_interval must be between 1s and 24h, got 10ms"},
      {[](Server::Options& o) { o.keepalive_max_ping_strikes = 0; },
       "--keepalive_max_ping_strikes must be"},
      {[](Server::Options& o) { o.max_connection_idle = absl::Hours(25); },
       "--max_connection_idle must be"},
      // 100,000 vehicles' packed answer takes 206 bytes each, more than 16 MiB.
      {[](Server::Options& o) { o.stream_max_vehicles = 100000; },
       "--stream_max_vehicles=100000 needs --max_message_bytes of at least 20601058 (a frame's "
       "packed answer takes 206 bytes per vehicle), not 16777216; raise it, lower "
       "--stream_max_vehicles to at most 81437, or turn streaming off with "
       "--stream_max_streams=0"},
      {[](Server::Options& o) { o.max_message_bytes = 65536; },
       "--stream_max_vehicles=1000 needs --max_message_bytes of at least 207058"},
      {[](Server::Options& o) {
         o.models[0].name = std::string(1000, 'n');
         o.stream_max_vehicles = 81437;
       },
       "--stream_max_vehicles=81437 needs --max_message_bytes of at least 16779046"},
  };
  EXPECT_TRUE(Options().Validate().ok());
  for (const Case& c : cases) {
    Server::Options o = Options();
    c.spoil(o);
    const absl::Status s = o.Validate();
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << c.message;
    EXPECT_THAT(s.message(), HasSubstr(c.message));
    EXPECT_EQ(Server::Start(o).status(), s) << "Start validates too";
  }
}

TEST_F(ServerTest, ValidateTakesStreamLimitsWhosePackedAnswersFit) {
  Server::Options o = Options();
  o.stream_max_vehicles = 81437;  // the most whose packed answer fits in 16 MiB
  EXPECT_TRUE(o.Validate().ok());
  o.stream_max_vehicles = 100000;
  o.max_message_bytes = 20601058;
  EXPECT_TRUE(o.Validate().ok());
  o.max_message_bytes = 1024;
  o.stream_max_streams = 0;  // no streams, no stream answers
  EXPECT_TRUE(o.Validate().ok());
}

// A gzip request is refused before it is inflated: 64 MiB of one repeated byte compresses to
// ~64 KiB, and the server must answer at once without holding the inflated message, while
// plain calls go on.
TEST_F(ServerTest, RefusesCompressedRequestsWithoutInflatingThem) {
  std::unique_ptr<Server> server = Start(Options());
  ASSERT_NE(server, nullptr);
  v1::PredictRequest bomb;
  bomb.set_model(std::string(64 << 20, 'a'));
  v1::PredictResponse response;
  grpc::ClientContext ctx;
  ctx.set_compression_algorithm(GRPC_COMPRESS_GZIP);
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(20));
  grpc::ChannelArguments args;
  args.SetMaxSendMessageSize(-1);
  auto stub = v1::TrajectoryPredictor::NewStub(grpc::CreateCustomChannel(
      "127.0.0.1:" + std::to_string(server->port()), grpc::InsecureChannelCredentials(), args));
  const grpc::Status status = stub->Predict(&ctx, bomb, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::UNIMPLEMENTED) << status.error_message();
  EXPECT_THAT(status.error_message(), HasSubstr("gzip"));

  std::mt19937_64 rng(1);
  v1::PredictRequest request;
  *request.mutable_scene() = client::GenerateScene(rng);
  grpc::ClientContext plain;
  EXPECT_TRUE(Stub(*server)->Predict(&plain, request, &response).ok());
}

// Stuck connections (a request whose headers never end) must not hold the metrics port's threads:
// with civetweb's defaults two of them blocked every scrape for ~30 s (HttpGet gives up after
// 5 s and returns "").
TEST_F(ServerTest, IdleConnectionsDoNotBlockTheMetricsEndpoint) {
  std::unique_ptr<Server> server = Start(Options());
  ASSERT_NE(server, nullptr);
  std::vector<int> idle;
  for (int i = 0; i < 4; ++i) {
    const int fd = socket(AF_INET, SOCK_STREAM, 0);
    ASSERT_GE(fd, 0);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(static_cast<uint16_t>(server->metrics_port()));
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ASSERT_EQ(connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
    // A request line whose headers never end, as a slow or stuck client would leave it.
    const char partial[] = "GET /metrics HTTP/1.1\r\nHost: x\r\n";
    ASSERT_EQ(write(fd, partial, sizeof partial - 1), static_cast<ssize_t>(sizeof partial - 1));
    idle.push_back(fd);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(200));  // let the server accept them
  EXPECT_THAT(HttpGet(server->metrics_port(), "/metrics"), HasSubstr("trajpred_requests_total"));
  for (int fd : idle) close(fd);
}

TEST_F(ServerTest, ServesOnTheChosenPortsAndRefusesToShareThem) {
  std::unique_ptr<Server> server = Start(Options());
  ASSERT_NE(server, nullptr);
  ASSERT_GT(server->port(), 0);
  ASSERT_GT(server->metrics_port(), 0);
  std::mt19937_64 rng(1);
  v1::PredictRequest request;
  *request.mutable_scene() = client::GenerateScene(rng);
  v1::PredictResponse response;
  grpc::ClientContext ctx;
  ASSERT_TRUE(Stub(*server)->Predict(&ctx, request, &response).ok());
  EXPECT_EQ(response.model().name(), "cnn");

  Server::Options same_port = Options();
  same_port.address = "127.0.0.1:" + std::to_string(server->port());
  same_port.metrics_address = "";
  absl::StatusOr<std::unique_ptr<Server>> second = Server::Start(same_port);
  EXPECT_EQ(second.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(second.status().message(),
              HasSubstr("cannot listen on " + same_port.address + ": address already in use"));

  Server::Options same_metrics = Options();
  same_metrics.metrics_address = "127.0.0.1:" + std::to_string(server->metrics_port());
  second = Server::Start(same_metrics);
  EXPECT_EQ(second.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(second.status().message(),
              HasSubstr("cannot serve metrics on " + same_metrics.metrics_address +
                        ": address already in use"));
  // The first server is untouched by both attempts.
  grpc::ClientContext again;
  EXPECT_TRUE(Stub(*server)->Predict(&again, request, &response).ok());
}

// civetweb held the metrics port for up to 2 s after the drained line, so a server restarted at
// once failed with "cannot serve metrics on ...: address already in use".
TEST_F(ServerTest, TheMetricsPortIsFreeOnceShutdownHasReturned) {
  std::unique_ptr<Server> first = Start(Options());
  ASSERT_NE(first, nullptr);
  first->Shutdown();  // returns after logging "drained"
  Server::Options o = Options();
  o.metrics_address = "127.0.0.1:" + std::to_string(first->metrics_port());
  std::unique_ptr<Server> second = Start(o);
  ASSERT_NE(second, nullptr);
  EXPECT_EQ(second->metrics_port(), first->metrics_port());
  EXPECT_THAT(HttpGet(second->metrics_port(), "/metrics"), HasSubstr("trajpred_requests_total"));
}

// A Unix domain socket for clients on the same host: served, not taken from a server already
// answering on it, taken over when only a dead server's socket file is left.
TEST_F(ServerTest, ServesOnAUnixSocketAndRefusesToShareIt) {
  const std::string path = dir_ + "/trajpred.sock";
  Server::Options options = Options();
  options.address = "unix:" + path;
  options.metrics_address = "";
  std::unique_ptr<Server> server = Start(options);
  ASSERT_NE(server, nullptr);
  std::mt19937_64 rng(2);
  v1::PredictRequest request;
  *request.mutable_scene() = client::GenerateScene(rng);
  auto stub = v1::TrajectoryPredictor::NewStub(
      grpc::CreateChannel("unix:" + path, grpc::InsecureChannelCredentials()));
  v1::PredictResponse response;
  {
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub->Predict(&ctx, request, &response).ok());
  }
  EXPECT_EQ(response.model().name(), "cnn");

  absl::StatusOr<std::unique_ptr<Server>> second = Server::Start(options);
  EXPECT_EQ(second.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(second.status().message(),
              HasSubstr("cannot listen on unix:" + path + ": address already in use"));
  {
    grpc::ClientContext ctx;
    EXPECT_TRUE(stub->Predict(&ctx, request, &response).ok()) << "the first server lost it";
  }

  Server::Options not_a_socket = options;
  not_a_socket.address = "unix:" + dir_ + "/cnn.safetensors";
  second = Server::Start(not_a_socket);
  EXPECT_THAT(second.status().message(), HasSubstr("the path exists and is not a socket"));
  Server::Options no_dir = options;
  no_dir.address = "unix:" + dir_ + "/absent/trajpred.sock";
  second = Server::Start(no_dir);
  EXPECT_THAT(second.status().message(), HasSubstr("/absent: no such file or directory"));

  server.reset();
  // A socket file nobody answers on, as a killed server leaves it.
  const int fd = socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::memcpy(addr.sun_path, path.data(), path.size());
  std::filesystem::remove(path);
  ASSERT_EQ(bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr), 0);
  close(fd);
  server = Start(options);
  ASSERT_NE(server, nullptr);
  auto again = v1::TrajectoryPredictor::NewStub(
      grpc::CreateChannel("unix:" + path, grpc::InsecureChannelCredentials()));
  grpc::ClientContext ctx;
  EXPECT_TRUE(again->Predict(&ctx, request, &response).ok());
}

TEST_F(ServerTest, AnUnwritablePortFileIsAStartupFailureNamingIt) {
  Server::Options o = Options();
  o.port_file = dir_ + "/missing/ports";
  absl::StatusOr<std::unique_ptr<Server>> server = Server::Start(o);
  EXPECT_EQ(server.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(server.status().message(), HasSubstr("cannot write --port_file " + o.port_file));
}

TEST_F(ServerTest, TriggerReloadChecksTheFilesAtOnce) {
  std::unique_ptr<Server> server = Start(Options());  // reload_interval 0: no polling
  ASSERT_NE(server, nullptr);
  auto stub = Stub(*server);
  auto version = [&] {
    v1::GetModelInfoRequest request;
    v1::GetModelInfoResponse response;
    grpc::ClientContext ctx;
    EXPECT_TRUE(stub->GetModelInfo(&ctx, request, &response).ok());
    return response.info().version();
  };
  const std::string first = version();
  const std::string next = ModelBytes(Architecture::kCnnLstm, 4);
  WriteFile(dir_ + "/cnn.safetensors", next);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_EQ(version(), first) << "nothing polls with reload_interval 0";
  server->TriggerReload();
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (version() == first && std::chrono::steady_clock::now() < until) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_EQ(version(), Sha256Hex(next));
}

// One worker, no inline compute and many concurrent BatchPredicts keep scenes queued: the gauge
// must be seen above zero during the load and back at zero after it.
TEST_F(ServerTest, QueuedScenesGaugeFollowsTheQueue) {
  Server::Options o = Options();
  o.workers = 1;
  o.inline_when_idle = false;
  std::unique_ptr<Server> server = Start(o);
  ASSERT_NE(server, nullptr);
  EXPECT_EQ(Metric(HttpGet(server->metrics_port(), "/metrics"), "trajpred_queued_scenes"), 0);
  BatchLoad load([&server] { return Stub(*server); }, /*callers=*/6);
  double most = 0;
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (most <= 0 && std::chrono::steady_clock::now() < until) {
    most = std::max(most,
                    Metric(HttpGet(server->metrics_port(), "/metrics"), "trajpred_queued_scenes"));
  }
  load.Stop();
  EXPECT_GT(most, 0) << "never saw a queued scene under load";
  EXPECT_EQ(load.broken() + load.not_accepted(), 0) << load.first_broken();
  EXPECT_EQ(Metric(HttpGet(server->metrics_port(), "/metrics"), "trajpred_queued_scenes"), 0);
}

// "Accepted" is a call whose handler ran before the drain: the server counts every call it answers
// by status code, so after the drain its OK count must equal the clients' and no accepted call may
// have failed. Calls whose handler ran during the drain are answered UNAVAILABLE saying so (and
// counted); calls racing the shutdown that no handler saw fail with UNAVAILABLE or CANCELLED.
TEST_F(ServerTest, ShutdownUnderLoadCompletesAcceptedCalls) {
  std::unique_ptr<Server> server = Start(Options());
  ASSERT_NE(server, nullptr);
  BatchLoad load([&server] { return Stub(*server); });
  load.WaitForOk(20);
  std::thread waiter([&] { server->Wait(); });
  const auto start = std::chrono::steady_clock::now();
  server->Shutdown();
  waiter.join();
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(10))
      << "the drain needs no grace period when every call completes";
  load.Stop();
  EXPECT_EQ(load.broken(), 0) << load.first_broken();
  const std::string metrics = server->MetricsText();  // the endpoint closed with the drain
  const std::regex line(
      "trajpred_requests_total\\{code=\"([A-Z_]+)\",method=\"BatchPredict\"\\} ([0-9]+)");
  int codes = 0;
  for (auto it = std::sregex_iterator(metrics.begin(), metrics.end(), line);
       it != std::sregex_iterator(); ++it, ++codes) {
    const std::string code = (*it)[1].str();
    const int count = std::stoi((*it)[2].str());
    if (code == "OK") {
      EXPECT_EQ(count, load.ok()) << "every call the clients saw OK, and no other, was answered OK";
    } else if (code == "UNAVAILABLE") {
      EXPECT_EQ(count, load.drained()) << "the calls that arrived during the drain";
    } else {
      EXPECT_EQ(count, 0) << code << ": an accepted call did not complete";
    }
  }
  EXPECT_EQ(codes, 17) << metrics;
}

// Calls still running when the grace period ends are answered UNAVAILABLE saying the server is
// shutting down (gRPC's own cancellation reaches the client as CANCELLED, which clients do not
// retry). One worker waiting up to 1 s for a fuller batch holds the calls in the queue.
TEST_F(ServerTest, CallsCutByTheGracePeriodEndUnavailable) {
  Server::Options o = Options();
  o.workers = 1;
  o.inline_when_idle = false;
  o.max_delay = absl::Seconds(1);
  o.grace_period = absl::ZeroDuration();
  std::unique_ptr<Server> server = Start(o);
  ASSERT_NE(server, nullptr);
  auto stub = Stub(*server);
  std::mt19937_64 rng(5);
  v1::PredictRequest request;
  *request.mutable_scene() = client::GenerateScene(rng);
  constexpr int kCalls = 8;
  AsyncCalls<v1::PredictResponse> calls;
  calls.Start(kCalls, absl::Seconds(60), [&](int, auto* c, auto done) {
    stub->async()->Predict(&c->ctx, &request, &c->response, std::move(done));
  });
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (Metric(HttpGet(server->metrics_port(), "/metrics"), "trajpred_calls_in_flight") < kCalls &&
         std::chrono::steady_clock::now() < until) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  server->Shutdown();
  ASSERT_TRUE(calls.AwaitAll(absl::Seconds(30)));
  for (const auto& c : calls.calls()) {
    EXPECT_EQ(c->status.error_code(), grpc::StatusCode::UNAVAILABLE) << c->status.error_message();
    EXPECT_THAT(c->status.error_message(), HasSubstr("shutting down"));
  }
  const std::string metrics = server->MetricsText();  // the endpoint closed with the drain
  EXPECT_THAT(metrics,
              HasSubstr("trajpred_requests_total{code=\"UNAVAILABLE\",method=\"Predict\"} " +
                        std::to_string(kCalls)));
}

}  // namespace
}  // namespace trajpred::testing
