// What a hostile client or a starved process must not do to the server: bodies that do not parse
// and strings that are not UTF-8 get a counted INVALID_ARGUMENT naming the message (and no log
// line per call), a client's long string is not echoed whole (so the status reaches the client
// unchanged), calls beyond the in-flight bound are refused and counted, and the file descriptor
// limit is raised at start.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "client/generated_scenes.h"
#include "gmock/gmock.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "grpcpp/generic/generic_stub.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "server/server.h"
#include "tests/server/in_process_server.h"
#include "tests/server/server_process.h"
#include "tests/server/test_models.h"
#include "trajpred/v1/trajpred.grpc.pb.h"

namespace trajpred::testing {
namespace {

namespace v1 = trajpred::v1;
using server::Server;
using ::testing::HasSubstr;

std::string CountLine(const std::string& method, const std::string& code) {
  return "trajpred_requests_total{code=\"" + code + "\",method=\"" + method + "\"} ";
}

// The status of one call of `method` with `body` as its raw request bytes.
grpc::Status RawCall(const std::shared_ptr<grpc::Channel>& channel, const std::string& method,
                     const std::string& body) {
  grpc::GenericStub stub(channel);
  grpc::Slice slice(body);
  grpc::ByteBuffer request(&slice, 1);
  grpc::ByteBuffer response;
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  std::mutex mu;
  std::condition_variable cv;
  bool done = false;
  grpc::Status status;
  stub.UnaryCall(&ctx, method, grpc::StubOptions(), &request, &response, [&](grpc::Status s) {
    std::lock_guard<std::mutex> lock(mu);
    status = std::move(s);
    done = true;
    cv.notify_all();
  });
  std::unique_lock<std::mutex> lock(mu);
  cv.wait(lock, [&] { return done; });
  return status;
}

// A PredictRequest whose model (field 1) holds `model` as it is, valid UTF-8 or not.
std::string PredictBodyWithModel(const std::string& model) {
  std::string body = "\x0a";
  body.push_back(static_cast<char>(model.size()));  // the tests keep it under 128 bytes
  return body + model;
}

class HardeningTest : public InProcessServerTest {};

// gRPC's typed handlers answered these UNIMPLEMENTED with an empty message, uncounted.
TEST_F(HardeningTest, AnUnparsableBodyIsInvalidArgumentNamingTheMessageAndIsCounted) {
  std::unique_ptr<Server> server = Start(Options());
  ASSERT_NE(server, nullptr);
  auto channel = Channel(server->port());
  // Field 2 (scene) as a length-delimited field claiming more bytes than follow.
  const std::string garbage = "\x12\x7f\x01\x02";
  for (const std::string method : {"Predict", "BatchPredict", "GetModelInfo", "ListModels"}) {
    const grpc::Status status =
        RawCall(channel, "/trajpred.v1.TrajectoryPredictor/" + method, garbage);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << method;
    EXPECT_THAT(status.error_message(),
                HasSubstr("the request body is not a valid trajpred.v1." + method + "Request"));
  }
  const std::string metrics = HttpGet(server->metrics_port(), "/metrics");
  for (const char* method : {"Predict", "BatchPredict", "GetModelInfo", "ListModels"}) {
    EXPECT_THAT(metrics, HasSubstr(CountLine(method, "INVALID_ARGUMENT") + "1")) << method;
  }
}

// A name over ~8 KiB echoed in the NOT_FOUND message made the status trailer exceed the client's
// metadata limit, and the client saw RESOURCE_EXHAUSTED ("retry") while the server counted
// NOT_FOUND.
TEST_F(HardeningTest, ALongModelNameIsNotFoundWithTheNameShortened) {
  std::unique_ptr<Server> server = Start(Options());
  ASSERT_NE(server, nullptr);
  auto stub = v1::TrajectoryPredictor::NewStub(Channel(server->port()));
  std::mt19937_64 rng(1);
  v1::PredictRequest request;
  *request.mutable_scene() = client::GenerateScene(rng);
  request.set_model(std::string(9000, 'x'));
  v1::PredictResponse response;
  grpc::ClientContext ctx;
  const grpc::Status status = stub->Predict(&ctx, request, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::NOT_FOUND) << status.error_message();
  EXPECT_THAT(status.error_message(), HasSubstr("(9000 bytes)"));
  EXPECT_THAT(status.error_message(), HasSubstr("serving: cnn"));
  EXPECT_LT(status.error_message().size(), 200u);

  v1::GetModelInfoRequest info;
  info.set_model(std::string(20000, 'y'));
  v1::GetModelInfoResponse info_response;
  grpc::ClientContext info_ctx;
  EXPECT_EQ(stub->GetModelInfo(&info_ctx, info, &info_response).error_code(),
            grpc::StatusCode::NOT_FOUND);
}

// One worker computing, many clients calling at once: the calls beyond the bound must come back
// RESOURCE_EXHAUSTED naming it and be counted as such; every other call is answered OK.
TEST_F(HardeningTest, CallsBeyondTheInFlightBoundAreRefusedAndCounted) {
  Server::Options o = Options();
  o.workers = 1;
  o.inline_when_idle = false;
  o.max_concurrent_calls = 16;
  // Only the in-flight bound is under test: a client thread starved by a loaded machine leaves
  // answers unread, and the bound on undelivered answers (its own test) would refuse first.
  o.max_undelivered_per_connection = 1000;
  std::unique_ptr<Server> server = Start(o);
  ASSERT_NE(server, nullptr);
  std::vector<std::unique_ptr<v1::TrajectoryPredictor::Stub>> stubs;
  for (int i = 0; i < 4; ++i)
    stubs.push_back(v1::TrajectoryPredictor::NewStub(Channel(server->port())));
  std::mt19937_64 rng(2);
  v1::BatchPredictRequest request;
  for (int i = 0; i < 32; ++i) *request.add_scenes() = client::GenerateScene(rng);
  constexpr int kCalls = 1000;
  AsyncCalls<v1::BatchPredictResponse> calls;
  calls.Start(kCalls, absl::Seconds(60), [&](int i, auto* c, auto done) {
    stubs[i % stubs.size()]->async()->BatchPredict(&c->ctx, &request, &c->response,
                                                   std::move(done));
  });
  ASSERT_TRUE(calls.AwaitAll(absl::Seconds(90)));
  int ok = 0, refused = 0;
  for (const auto& c : calls.calls()) {
    if (c->status.ok()) {
      ++ok;
      continue;
    }
    EXPECT_EQ(c->status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED)
        << c->status.error_message();
    EXPECT_THAT(c->status.error_message(), HasSubstr("16 calls in flight"));
    EXPECT_THAT(c->status.error_message(), HasSubstr("--max_concurrent_calls"));
    ++refused;
  }
  EXPECT_GT(refused, 0) << "1000 calls at once on one worker should pass 16 in flight";
  EXPECT_GE(ok, 16);
  const std::string metrics = HttpGet(server->metrics_port(), "/metrics");
  EXPECT_THAT(metrics,
              HasSubstr(CountLine("BatchPredict", "RESOURCE_EXHAUSTED") + std::to_string(refused)));
  EXPECT_THAT(metrics, HasSubstr(CountLine("BatchPredict", "OK") + std::to_string(ok)));
  EXPECT_THAT(metrics, HasSubstr("trajpred_calls_capacity 16"));
}

// Protobuf logged a line for every such call (5 MB in 5 s from one client). The status says
// which field; the server's log stays quiet.
TEST_F(HardeningTest, InvalidUtf8IsInvalidArgumentWithoutALogLinePerCall) {
  ServerProcess server({"--model=cnn=" + dir_ + "/cnn.safetensors"});
  auto channel = server.Channel();
  constexpr int kCalls = 200;
  for (int i = 0; i < kCalls; ++i) {
    const grpc::Status status = RawCall(channel, "/trajpred.v1.TrajectoryPredictor/Predict",
                                        PredictBodyWithModel("bad\xc3\x28name"));
    ASSERT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << status.error_message();
    ASSERT_THAT(status.error_message(),
                HasSubstr("not a valid trajpred.v1.PredictRequest: field "
                          "trajpred.v1.PredictRequest.model is not valid UTF-8"));
  }
  const std::string log = server.Log();
  size_t lines = 0;
  for (size_t at = log.find("UTF-8"); at != std::string::npos; at = log.find("UTF-8", at + 1)) {
    ++lines;
  }
  EXPECT_LE(lines, 1u) << log.substr(0, 2000);
  EXPECT_THAT(HttpGet(server.metrics_port(), "/metrics"),
              HasSubstr(CountLine("Predict", "INVALID_ARGUMENT") + std::to_string(kCalls)));
}

// Every connection is a file descriptor: the server raises its soft limit to the hard one (a
// child inherits the limits of the test, lowered here for the start only).
TEST_F(HardeningTest, TheFileDescriptorLimitIsRaisedToTheHardLimit) {
  rlimit saved{};
  ASSERT_EQ(getrlimit(RLIMIT_NOFILE, &saved), 0);
  if (saved.rlim_max != RLIM_INFINITY && saved.rlim_max <= 256) {
    GTEST_SKIP() << "the hard limit leaves nothing to raise";
  }
  rlimit low = saved;
  low.rlim_cur = 200;
  ASSERT_EQ(setrlimit(RLIMIT_NOFILE, &low), 0);
  std::unique_ptr<ServerProcess> server;
  server = std::make_unique<ServerProcess>(
      std::vector<std::string>{"--model=cnn=" + dir_ + "/cnn.safetensors"});
  ASSERT_EQ(setrlimit(RLIMIT_NOFILE, &saved), 0);
  const std::string hard =
      saved.rlim_max == RLIM_INFINITY ? "unlimited" : std::to_string(saved.rlim_max);
  EXPECT_THAT(server->Log(),
              HasSubstr("fd_limit soft=" + hard + " hard=" + hard + " soft_before=200"));
}

// A liveness probe must make a real RPC (a TCP probe passes on a dead listener) yet not fail while
// a model is missing: "liveness" is SERVING whenever the server answers, "" only with weights.
TEST_F(HardeningTest, LivenessIsServingWhileTheDefaultModelIsMissing) {
  Server::Options o = Options();
  o.models = {{"missing", dir_ + "/missing.safetensors"}};
  std::unique_ptr<Server> server = Start(o);
  ASSERT_NE(server, nullptr);
  auto health = grpc::health::v1::Health::NewStub(Channel(server->port()));
  auto status_of = [&](const std::string& service) {
    grpc::health::v1::HealthCheckRequest request;
    request.set_service(service);
    grpc::health::v1::HealthCheckResponse response;
    grpc::ClientContext ctx;
    EXPECT_TRUE(health->Check(&ctx, request, &response).ok()) << service;
    return response.status();
  };
  EXPECT_EQ(status_of(""), grpc::health::v1::HealthCheckResponse::NOT_SERVING);
  EXPECT_EQ(status_of("liveness"), grpc::health::v1::HealthCheckResponse::SERVING);
}

// gRPC 1.51 stops accepting for good after an accept() fails with EMFILE, while the port still
// completes TCP handshakes (a TCP probe passes, every RPC times out). The server must notice,
// drain and exit 3 for its supervisor to start a fresh listener, which then serves.
TEST_F(HardeningTest, RunningOutOfFileDescriptorsDrainsAndExitsForARestart) {
#if defined(__SANITIZE_ADDRESS__)
  // The sanitizers' runtime needs descriptors of its own (UBSan's vptr check tests memory for
  // readability through a pipe), so with none left it reports a valid object as invalid and
  // aborts the drain. The release build runs this test.
  GTEST_SKIP() << "out-of-descriptors is not testable under the sanitizers' runtime";
#endif
  const std::vector<std::string> args = {"--model=cnn=" + dir_ + "/cnn.safetensors",
                                         "--grace_period=1s"};
  ServerProcess server(args, /*max_fds=*/64);
  std::vector<int> sockets;
  for (int i = 0; i < 100; ++i) {
    const int fd = socket(AF_INET, SOCK_STREAM, 0);
    ASSERT_GE(fd, 0);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(static_cast<uint16_t>(server.port()));
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
      close(fd);
      break;
    }
    sockets.push_back(fd);
  }
  const int code = server.Wait(20);
  for (int fd : sockets) close(fd);
  EXPECT_EQ(code, 3) << server.Log();
  EXPECT_THAT(server.Log(), HasSubstr("listener_failed"));

  ServerProcess restarted(args);
  auto stub = v1::TrajectoryPredictor::NewStub(restarted.Channel());
  v1::ListModelsResponse models;
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  EXPECT_TRUE(stub->ListModels(&ctx, v1::ListModelsRequest(), &models).ok());
}

// During --drain_delay health says NOT_SERVING (endpoints and balancers move away) while calls,
// also on new connections, are still answered OK; the port closes only after it.
TEST_F(HardeningTest, TheDrainDelayAnswersCallsWhileHealthIsNotServing) {
  Server::Options o = Options();
  o.drain_delay = absl::Seconds(2);
  o.grace_period = absl::Seconds(1);
  std::unique_ptr<Server> server = Start(o);
  ASSERT_NE(server, nullptr);
  const int port = server->port();
  auto status_of = [port](const std::string& service) {
    auto health = grpc::health::v1::Health::NewStub(Channel(port));
    grpc::health::v1::HealthCheckRequest request;
    request.set_service(service);
    grpc::health::v1::HealthCheckResponse response;
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
    const grpc::Status s = health->Check(&ctx, request, &response);
    return s.ok() ? response.status() : grpc::health::v1::HealthCheckResponse::UNKNOWN;
  };
  auto predict = [port] {
    auto stub = v1::TrajectoryPredictor::NewStub(Channel(port));
    std::mt19937_64 rng(2);
    v1::PredictRequest request;
    *request.mutable_scene() = client::GenerateScene(rng);
    v1::PredictResponse response;
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
    return stub->Predict(&ctx, request, &response);
  };
  ASSERT_EQ(status_of(""), grpc::health::v1::HealthCheckResponse::SERVING);
  const auto start = std::chrono::steady_clock::now();
  std::thread shutdown([&server] { server->Shutdown(); });
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_EQ(status_of(""), grpc::health::v1::HealthCheckResponse::NOT_SERVING);
  EXPECT_EQ(status_of("trajpred.v1.TrajectoryPredictor"),
            grpc::health::v1::HealthCheckResponse::NOT_SERVING);
  const grpc::Status during = predict();
  EXPECT_TRUE(during.ok()) << during.error_code() << " " << during.error_message();
  shutdown.join();
  EXPECT_GE(std::chrono::steady_clock::now() - start, std::chrono::seconds(2))
      << "the port closed before the drain delay was over";
  const grpc::Status after = predict();
  EXPECT_EQ(after.error_code(), grpc::StatusCode::UNAVAILABLE) << after.error_message();
}

}  // namespace
}  // namespace trajpred::testing
