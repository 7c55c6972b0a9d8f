// Three trajpred-server replicas on 127.0.0.1, 127.0.0.2 and 127.0.0.3 (all loopback on Linux)
// behind one ipv4: target: the clients' round_robin spreads calls evenly, a replica SIGKILLed or
// SIGTERMed under load costs no failed call (the calls it held are retried on the others; a
// SIGTERMed one first reports NOT_SERVING for --drain_delay, as in a rolling update, so no call
// is still arriving when its port closes), a restarted replica gets calls again, and a replayed
// SceneStream whose replica dies goes on on another one. Counts and exit codes only, no timing:
// the machine may be loaded or sanitized.
#include <signal.h>

#include <chrono>
#include <fstream>
#include <future>
#include <memory>
#include <nlohmann/json.hpp>
#include <regex>
#include <string>
#include <thread>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/server/server_process.h"

namespace trajpred::testing {
namespace {

using ::testing::HasSubstr;

constexpr int kReplicas = 3;

// A value of one replica's /metrics: the sample line starting with `series` ("name{labels}" as
// the server prints it); -1 when absent.
double Metric(int metrics_port, const std::string& series) {
  const std::string body = HttpGet(metrics_port, "/metrics");
  const size_t at = body.find("\n" + series + " ");
  if (at == std::string::npos) return -1;
  return std::stod(body.substr(at + series.size() + 2));
}

// Predict / BatchPredict calls a replica answered OK.
double OkCalls(int metrics_port, const std::string& method) {
  return Metric(metrics_port, "trajpred_requests_total{code=\"OK\",method=\"" + method + "\"}");
}

// Polls `condition` every 20 ms for at most `limit`; whether it held.
template <typename Condition>
bool Eventually(Condition condition, std::chrono::seconds limit = std::chrono::seconds(30)) {
  const auto until = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < until) {
    if (condition()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return condition();
}

class ReplicasTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = MakeTempDir("replicas");
    WriteFile(dir_ + "/m.safetensors", ModelBytes(Architecture::kCnnLstm, 9));
    for (int i = 0; i < kReplicas; ++i) {
      ASSERT_NO_FATAL_FAILURE(Start(i, 0));
      ports_.push_back(replicas_[i]->port());
    }
    target_ = "ipv4:";
    for (int i = 0; i < kReplicas; ++i) {
      target_ += (i > 0 ? "," : "") + Address(i, ports_[i]);
    }
  }

  static std::string Address(int i, int port) {
    return "127.0.0." + std::to_string(i + 1) + ":" + std::to_string(port);
  }

  // Replica i on 127.0.0.(i+1):port (0: a free one), its metrics on 127.0.0.1.
  void Start(int i, int port) {
    auto replica = std::make_unique<ServerProcess>(
        std::vector<std::string>{"--model", "m=" + dir_ + "/m.safetensors", "--address",
                                 Address(i, port), "--drain_delay=1s", "--grace_period=20s"});
    if (static_cast<int>(replicas_.size()) <= i) replicas_.resize(i + 1);
    replicas_[i] = std::move(replica);
  }

  // Stops replica i with `sig` and starts it again on the same address.
  void Restart(int i, int sig) {
    replicas_[i]->Signal(sig);
    const int code = replicas_[i]->Wait(60);
    if (sig == SIGTERM) {
      EXPECT_EQ(code, 0) << "a SIGTERMed replica exits 0 after its drain:\n" << replicas_[i]->Log();
    }
    replicas_[i].reset();
    ASSERT_NO_FATAL_FAILURE(Start(i, ports_[i]));
  }

  // trajpred-load's JSON report of a run on the replicas, started in the background.
  std::future<std::pair<int, std::string>> StartLoad(const std::string& args) {
    const std::string command =
        std::string(TRAJPRED_LOAD_BINARY) + " --json --warmup=0s --target=" + target_ + " " + args;
    return std::async(std::launch::async, [command] {
      int code = -1;
      std::string out = RunCommand(command, &code);
      return std::make_pair(code, out);
    });
  }

  static nlohmann::json Report(const std::pair<int, std::string>& run) {
    EXPECT_EQ(run.first, 0) << run.second;
    const std::string& out = run.second;
    const size_t start = out.rfind('\n', out.size() - 2);
    return nlohmann::json::parse(out.substr(start == std::string::npos ? 0 : start + 1));
  }

  // Calls of `method` answered OK by replica i so far.
  double Calls(int i, const std::string& method) const {
    return OkCalls(replicas_[i]->metrics_port(), method);
  }

  // Runs a 10 s load, and when every replica has taken calls, stops replica `victim` with `sig`
  // and starts it again: no call of the load fails, and the restarted replica takes calls.
  void LoseAReplicaUnderLoad(const std::string& load_args, const std::string& method, int victim,
                             int sig) {
    auto load = StartLoad("--duration=10s " + load_args);
    ASSERT_TRUE(Eventually([&] {
      for (int i = 0; i < kReplicas; ++i) {
        if (Calls(i, method) < 20) return false;
      }
      return true;
    })) << "the load did not reach every replica";
    ASSERT_NO_FATAL_FAILURE(Restart(victim, sig));
    const bool traffic_again = Eventually([&] { return Calls(victim, method) > 0; });
    const nlohmann::json report = Report(load.get());
    EXPECT_TRUE(report["errors"].empty()) << report.dump();
    EXPECT_GT(report["ok"].get<int64_t>(), 0) << report.dump();
    EXPECT_EQ(report["ok"], report["calls"]) << report.dump();
    EXPECT_TRUE(traffic_again || Calls(victim, method) > 0)
        << "the restarted replica got no call:\n"
        << replicas_[victim]->Log();
  }

  std::string dir_;
  std::vector<std::unique_ptr<ServerProcess>> replicas_;
  std::vector<int> ports_;
  std::string target_;
};

TEST_F(ReplicasTest, RoundRobinSpreadsCallsEvenly) {
  const nlohmann::json report = Report(StartLoad("--duration=3s --concurrency=6").get());
  EXPECT_TRUE(report["errors"].empty()) << report.dump();
  double sum = 0;
  std::vector<double> calls;
  for (int i = 0; i < kReplicas; ++i) {
    calls.push_back(Calls(i, "Predict"));
    sum += calls.back();
  }
  EXPECT_GE(sum, report["ok"].get<double>());
  const double mean = sum / kReplicas;
  for (int i = 0; i < kReplicas; ++i) {
    EXPECT_GE(calls[i], 0.8 * mean) << "replica " << i << " of " << ::testing::PrintToString(calls);
    EXPECT_LE(calls[i], 1.2 * mean) << "replica " << i << " of " << ::testing::PrintToString(calls);
  }
}

TEST_F(ReplicasTest, AReplicaKilledUnderLoadFailsNoCallAndGetsCallsWhenBack) {
  LoseAReplicaUnderLoad("--concurrency=8", "Predict", 1, SIGKILL);
}

// A rolling update: the replica drains and exits 0, its calls go to the others meanwhile.
TEST_F(ReplicasTest, AReplicaStoppedUnderLoadFailsNoCallAndGetsCallsWhenBack) {
  LoseAReplicaUnderLoad("--mode=batch --batch=32 --concurrency=4", "BatchPredict", 2, SIGTERM);
}

// The stream is bound to one replica: when it is killed, replay reopens the stream on another
// and goes on from the next frame; every frame is answered or counted lost, and predictions
// resume once the new replica's tracks have 3 s (30 frames) of history.
TEST_F(ReplicasTest, AReplayedStreamGoesOnOnAnotherReplicaWhenItsReplicaDies) {
  const std::string chunk =
      std::string(TRAJPRED_SHARED_DATA_DIR) + "/ngsim/us101-0750am-0805am-first65535.csv";
  if (!std::ifstream(chunk)) GTEST_SKIP() << "the shared NGSIM chunk is absent: " << chunk;
  const std::string command = std::string(TRAJPRED_CLIENT_BINARY) + " replay --ngsim " + chunk +
                              " --frames 8-540 --rate lockstep --target=" + target_;
  auto replay = std::async(std::launch::async, [command] {
    int code = -1;
    std::string out = RunCommand(command, &code);
    return std::make_pair(code, out);
  });
  // The replica holding the stream, once it has predicted a fair part of the frames.
  int holder = -1;
  ASSERT_TRUE(Eventually([&] {
    for (int i = 0; i < kReplicas; ++i) {
      if (Metric(replicas_[i]->metrics_port(), "trajpred_stream_frames_predicted_total") >= 100) {
        holder = i;
        return true;
      }
    }
    return false;
  })) << "no replica predicted 100 frames";
  replicas_[holder]->Signal(SIGKILL);
  replicas_[holder]->Wait(30);
  const auto [code, out] = replay.get();
  ASSERT_EQ(code, 0) << out;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(out, m, std::regex(R"(\nresults (\d+), skipped by the server 0)")))
      << out;
  const int results = std::stoi(m[1]);
  ASSERT_TRUE(std::regex_search(out, m, std::regex(R"(\nreconnects 1, frames lost (\d+) )")))
      << out;
  const int lost = std::stoi(m[1]);
  EXPECT_EQ(results + lost, 540 - 8 + 1) << out;
  EXPECT_LE(lost, 1) << "lockstep has at most one frame in flight:\n" << out;
  EXPECT_THAT(out, HasSubstr("tracks restart on the next replica"));
  ASSERT_TRUE(std::regex_search(out, m, std::regex(R"(predictions resumed at frame \d+, (\d+) )")))
      << out;
  EXPECT_GE(std::stoi(m[1]), 30) << out;
  double received_elsewhere = 0;
  for (int i = 0; i < kReplicas; ++i) {
    if (i != holder) {
      received_elsewhere +=
          Metric(replicas_[i]->metrics_port(), "trajpred_stream_frames_received_total");
    }
  }
  EXPECT_GT(received_elsewhere, 0);
}

}  // namespace
}  // namespace trajpred::testing
