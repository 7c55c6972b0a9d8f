// A client that sends calls and never reads their answers (an HTTP/2 receive window of 0) must
// not lock other clients out of unary calls, and the answers it leaves unread must not be held
// forever. The hostile client is raw HTTP/2 over a socket: gRPC's own client always opens its
// window for a message it is waiting for.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "client/generated_scenes.h"
#include "gmock/gmock.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "server/server.h"
#include "tests/server/in_process_server.h"
#include "tests/server/server_process.h"
#include "trajpred/v1/trajpred.grpc.pb.h"

namespace trajpred::testing {
namespace {

namespace v1 = trajpred::v1;
using server::Server;
using ::testing::HasSubstr;

// One HTTP/2 connection that announces a receive window of 0 and never grants more, so the
// server can send headers (and trailers-only answers) but no message. It acknowledges SETTINGS
// and PING as a live client does, and keeps the header blocks it receives.
class NonReadingConnection {
 public:
  explicit NonReadingConnection(int port) : port_(port) {
    fd_ = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(static_cast<uint16_t>(port));
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    connected_ = fd_ >= 0 && connect(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0;
    if (!connected_) return;
    Send("PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n");
    // SETTINGS_INITIAL_WINDOW_SIZE (4) = 0.
    Frame(kSettings, 0, 0, std::string("\x00\x04\x00\x00\x00\x00", 6));
  }
  ~NonReadingConnection() {
    if (fd_ >= 0) close(fd_);
  }

  bool connected() const { return connected_; }

  // Sends `n` Predict calls, each a new stream whose request is complete.
  void SendPredicts(int n, const v1::PredictRequest& request) {
    const std::string body = request.SerializeAsString();
    std::string message(5, '\0');
    for (int shift = 24, i = 1; shift >= 0; shift -= 8, ++i) {
      message[i] = static_cast<char>((body.size() >> shift) & 0xff);
    }
    message += body;
    const std::string authority = "127.0.0.1:" + std::to_string(port_);
    std::string headers;
    headers += "\x83";                                                       // :method POST
    headers += "\x86";                                                       // :scheme http
    headers += Literal("\x04", "/trajpred.v1.TrajectoryPredictor/Predict");  // :path
    headers += Literal("\x01", authority);                                   // :authority
    headers += Literal("\x0f\x10", "application/grpc");                      // content-type
    headers += Literal(std::string("\x00\x02te", 4), "trailers");
    for (int i = 0; i < n; ++i) {
      Frame(kHeaders, kEndHeaders, next_stream_, headers);
      Frame(kData, kEndStream, next_stream_, message);
      next_stream_ += 2;
    }
  }

  // Reads what has arrived without blocking; answers SETTINGS and PING.
  void Pump() {
    char buf[16384];
    for (ssize_t n; (n = recv(fd_, buf, sizeof buf, MSG_DONTWAIT)) > 0;) in_.append(buf, n);
    while (in_.size() >= 9) {
      const size_t length = (static_cast<uint8_t>(in_[0]) << 16) |
                            (static_cast<uint8_t>(in_[1]) << 8) | static_cast<uint8_t>(in_[2]);
      if (in_.size() < 9 + length) break;
      const uint8_t type = in_[3], flags = in_[4];
      const std::string payload = in_.substr(9, length);
      in_.erase(0, 9 + length);
      if (type == kSettings && !(flags & kAck)) Frame(kSettings, kAck, 0, "");
      if (type == kPing && !(flags & kAck)) Frame(kPing, kAck, 0, payload);
      if (type == kHeaders || type == kContinuation) header_blocks_ += payload;
    }
  }

  // Everything the server sent in HEADERS frames (gRPC sends grpc-message as a plain literal).
  const std::string& header_blocks() const { return header_blocks_; }

 private:
  static constexpr uint8_t kData = 0, kHeaders = 1, kSettings = 4, kPing = 6, kContinuation = 9;
  static constexpr uint8_t kEndStream = 1, kAck = 1, kEndHeaders = 4;

  // An HPACK literal without indexing: `name` is the encoded name part, `value` is raw.
  static std::string Literal(const std::string& name, const std::string& value) {
    return name + static_cast<char>(value.size()) + value;  // the values here are < 127 bytes
  }
  void Frame(uint8_t type, uint8_t flags, uint32_t stream, const std::string& payload) {
    std::string frame(9, '\0');
    frame[0] = static_cast<char>(payload.size() >> 16);
    frame[1] = static_cast<char>(payload.size() >> 8);
    frame[2] = static_cast<char>(payload.size());
    frame[3] = static_cast<char>(type);
    frame[4] = static_cast<char>(flags);
    for (int i = 0; i < 4; ++i) frame[5 + i] = static_cast<char>(stream >> (24 - 8 * i));
    Send(frame + payload);
  }
  void Send(const std::string& bytes) {
    for (size_t sent = 0; sent < bytes.size();) {
      const ssize_t n = send(fd_, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL);
      if (n <= 0) return;
      sent += n;
    }
  }

  const int port_;
  int fd_ = -1;
  bool connected_ = false;
  uint32_t next_stream_ = 1;
  std::string in_;
  std::string header_blocks_;
};

// The value of the series `series` (name and labels) in a Prometheus text page; -1 if absent.
double Metric(const std::string& text, const std::string& series) {
  const size_t at = text.find("\n" + series + " ");
  if (at == std::string::npos) return -1;
  return std::stod(text.substr(at + series.size() + 2));
}

std::string PredictCount(const std::string& code) {
  return "trajpred_requests_total{code=\"" + code + "\",method=\"Predict\"}";
}

class SlowReaderTest : public InProcessServerTest {
 protected:
  void SetUp() override {
    InProcessServerTest::SetUp();
    std::mt19937_64 rng(7);
    *request_.mutable_scene() = client::GenerateScene(rng);
  }

  // Pumps `connections` until `done` holds of the metrics page or 60 s pass; the last page.
  std::string AwaitMetrics(const Server& server,
                           std::vector<std::unique_ptr<NonReadingConnection>>& connections,
                           const std::function<bool(const std::string&)>& done) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    std::string text;
    do {
      for (auto& c : connections) c->Pump();
      text = HttpGet(server.metrics_port(), "/metrics");
      if (done(text)) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    } while (std::chrono::steady_clock::now() < until);
    return text;
  }

  grpc::Status WellBehavedPredict(const Server& server) const {
    v1::PredictResponse response;
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(20));
    return Stub(server)->Predict(&ctx, request_, &response);
  }

  v1::PredictRequest request_;
};

// Four connections fill the server's whole unary budget with answers they never read; a call
// counted until its answer was sent kept every other client at RESOURCE_EXHAUSTED for as long
// as those connections stayed open. An answered call must leave the budget, and a connection
// whose answers wait unread is refused on its own.
TEST_F(SlowReaderTest, AClientThatDoesNotReadCannotLockOthersOut) {
  constexpr int kConnections = 4, kPerConnection = 8;
  constexpr int kCalls = kConnections * kPerConnection;
  Server::Options o = Options();
  o.max_concurrent_calls = kCalls;
  o.max_undelivered_per_connection = kPerConnection;
  o.send_timeout = absl::Hours(1);
  absl::StatusOr<std::unique_ptr<Server>> server = Server::Start(o);
  ASSERT_TRUE(server.ok()) << server.status();
  std::vector<std::unique_ptr<NonReadingConnection>> connections;
  for (int i = 0; i < kConnections; ++i) {
    connections.push_back(std::make_unique<NonReadingConnection>((*server)->port()));
    ASSERT_TRUE(connections.back()->connected());
    connections.back()->SendPredicts(kPerConnection, request_);
  }
  // Every call fits the budget, so each is computed; none of the answers can be sent.
  std::string metrics = AwaitMetrics(**server, connections, [&](const std::string& text) {
    return Metric(text, PredictCount("OK")) == kCalls;
  });
  ASSERT_EQ(Metric(metrics, PredictCount("OK")), kCalls) << metrics;

  // As many again: each connection is at its bound of unread answers.
  for (auto& c : connections) c->SendPredicts(kPerConnection, request_);
  metrics = AwaitMetrics(**server, connections, [&](const std::string& text) {
    return Metric(text, PredictCount("RESOURCE_EXHAUSTED")) == kCalls &&
           Metric(text, "trajpred_calls_in_flight") == 0 &&
           Metric(text, "trajpred_calls_undelivered") == kCalls;
  });
  ASSERT_EQ(Metric(metrics, PredictCount("RESOURCE_EXHAUSTED")), kCalls) << metrics;
  EXPECT_EQ(Metric(metrics, "trajpred_calls_in_flight"), 0) << metrics;
  EXPECT_EQ(Metric(metrics, "trajpred_calls_undelivered"), kCalls) << metrics;
  for (auto& c : connections) {
    // The refusals are trailers only, which flow control does not hold back.
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    while (c->header_blocks().find("--max_undelivered_per_connection") == std::string::npos &&
           std::chrono::steady_clock::now() < until) {
      c->Pump();
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    EXPECT_THAT(c->header_blocks(), HasSubstr("its client is not reading them"));
    EXPECT_THAT(c->header_blocks(), HasSubstr("--max_undelivered_per_connection"));
  }

  // Another client is served while those connections stay open.
  const grpc::Status status = WellBehavedPredict(**server);
  EXPECT_TRUE(status.ok()) << status.error_code() << ": " << status.error_message();
}

// Unread answers are not held forever: after --send_timeout the calls are cancelled, counted,
// and their memory given back, while the connection stays open.
TEST_F(SlowReaderTest, AnswersNotReadWithinTheSendTimeoutAreCancelledAndCounted) {
  constexpr int kCalls = 8;
  Server::Options o = Options();
  o.send_timeout = absl::Milliseconds(300);
  absl::StatusOr<std::unique_ptr<Server>> server = Server::Start(o);
  ASSERT_TRUE(server.ok()) << server.status();
  std::vector<std::unique_ptr<NonReadingConnection>> connections;
  connections.push_back(std::make_unique<NonReadingConnection>((*server)->port()));
  ASSERT_TRUE(connections.back()->connected());
  connections.back()->SendPredicts(kCalls, request_);
  const std::string metrics = AwaitMetrics(**server, connections, [&](const std::string& text) {
    return Metric(text, "trajpred_calls_send_timeouts_total") == kCalls &&
           Metric(text, "trajpred_calls_undelivered") == 0;
  });
  EXPECT_EQ(Metric(metrics, PredictCount("OK")), kCalls) << metrics;
  EXPECT_EQ(Metric(metrics, "trajpred_calls_send_timeouts_total"), kCalls) << metrics;
  EXPECT_EQ(Metric(metrics, "trajpred_calls_undelivered"), 0) << metrics;
  EXPECT_EQ(Metric(metrics, "trajpred_calls_in_flight"), 0) << metrics;
  const grpc::Status status = WellBehavedPredict(**server);
  EXPECT_TRUE(status.ok()) << status.error_code() << ": " << status.error_message();
}

}  // namespace
}  // namespace trajpred::testing
