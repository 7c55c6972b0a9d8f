// A 5,000-vehicle corridor (5 lanes of 1,000 vehicles 50 ft apart, each lane at its own speed, so
// that side-lane neighbours change; 75 frames at 10 Hz) replayed by trajpred-client in lockstep
// against three trajpred-server replicas on 127.0.0.1, 127.0.0.2 and 127.0.0.3:
//   - in 3 sections over the 3 replicas (one stream each), every vehicle's answer at every frame
//     is the one a single stream over the whole corridor gives, exactly (futures, neighbours,
//     slot mask, model, as the predictions file prints them), and the halo check finds nothing;
//   - with the replica of section 1 SIGKILLed mid-run, that section's stream goes on on another
//     replica from the next frame; the answers of the other sections stay exact throughout;
//     section 1's are exact up to the frame before the break and again from 30 frames (3 s of
//     history on the new replica's tracks) after its first frame there, and in between its
//     vehicles have no model answer (their histories are too short on the new replica);
//   - separate clients (one stream each) started with different --shuffle_seed land on the
//     replica the seed puts first (trajpred_stream_streams_total of each replica's /metrics), so
//     their streams spread over the replicas.
// Counts and equalities only, no timing. The model is a cnn_lstm trained on complete scenes, so
// that every answer reads all nine slots' histories.
#include <signal.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <future>
#include <map>
#include <memory>
#include <regex>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include "client/connection.h"
#include "client/replay_input.h"
#include "client/replay_predictions.h"
#include "client/replay_sections.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "model/tracks/frame_index.h"
#include "tests/server/server_process.h"
#include "tests/tracks/synthetic_traffic.h"

namespace trajpred::testing {
namespace {

constexpr int kReplicas = 3;
constexpr int kLanes = 5;
constexpr int kPerLane = 1000;
constexpr int32_t kLastFrame = 74;
constexpr int kHistoryFrames = 30;  // 3 s at 10 Hz: a new stream's first predictions

double Metric(int metrics_port, const std::string& series) {
  const std::string body = HttpGet(metrics_port, "/metrics");
  const size_t at = body.find("\n" + series + " ");
  if (at == std::string::npos) return -1;
  return std::stod(body.substr(at + series.size() + 2));
}

template <typename Condition>
bool Eventually(Condition condition, std::chrono::seconds limit = std::chrono::seconds(300)) {
  const auto until = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < until) {
    if (condition()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return condition();
}

// What the predictions file says of one vehicle at one frame, as printed.
using Key = std::pair<int64_t, int64_t>;  // frame, vehicle
std::map<Key, client::PredictionRow> ReadRows(const std::string& path) {
  absl::StatusOr<std::vector<client::PredictionRow>> rows = client::ReadPredictions(path);
  EXPECT_TRUE(rows.ok()) << rows.status();
  std::map<Key, client::PredictionRow> out;
  if (!rows.ok()) return out;
  for (client::PredictionRow& r : *rows) {
    const Key key{r.frame, r.vehicle};
    EXPECT_TRUE(out.emplace(key, std::move(r)).second)
        << "twice: " << key.first << " " << key.second;
  }
  return out;
}

bool Same(const client::PredictionRow& a, const client::PredictionRow& b) {
  return std::tie(a.time_us, a.model, a.version, a.fallback, a.future, a.neighbours, a.slot_mask) ==
         std::tie(b.time_us, b.model, b.version, b.fallback, b.future, b.neighbours, b.slot_mask);
}

class SectionsTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(MakeTempDir("sections"));
    // Each lane at its own speed (3.8-4.6 ft/frame), lanes staggered by 10 ft.
    std::vector<SyntheticVehicle> vehicles;
    for (int lane = 1; lane <= kLanes; ++lane) {
      for (int k = 0; k < kPerLane; ++k) {
        vehicles.push_back(Straight(static_cast<int32_t>((lane - 1) * kPerLane + k + 1), lane,
                                    50.0 * k + 10.0 * lane, 0, kLastFrame, 3.6 + 0.2 * lane));
      }
    }
    std::ofstream(*dir_ + "/corridor.csv") << Render(vehicles, {});
    // A small road for the spread of separate clients.
    std::ofstream(*dir_ + "/small.csv") << Render(Convoy(1, 1, 2, 0, 5, 50, 0, 9), {});
    std::ofstream(*dir_ + "/m.safetensors", std::ios::binary)
        << ModelBytes(Architecture::kCnnLstm, 9);
  }
  static void TearDownTestSuite() {
    std::filesystem::remove_all(*dir_);
    delete dir_;
  }

  void SetUp() override {
    for (int i = 0; i < kReplicas; ++i) {
      replicas_.push_back(std::make_unique<ServerProcess>(std::vector<std::string>{
          "--model", "m=" + *dir_ + "/m.safetensors", "--address",
          "127.0.0." + std::to_string(i + 1) + ":0", "--stream_max_vehicles=6000"}));
      addresses_.push_back("127.0.0." + std::to_string(i + 1) + ":" +
                           std::to_string(replicas_.back()->port()));
    }
    target_ = "ipv4:" + addresses_[0] + "," + addresses_[1] + "," + addresses_[2];
  }

  // The replica that --shuffle_seed=seed puts at place `place` of the order.
  int ReplicaAt(uint64_t seed, int place) const {
    const std::string t = client::ShuffledTargets(client::ListedTargets(target_), seed)[place];
    for (int i = 0; i < kReplicas; ++i) {
      if (t == "ipv4:" + addresses_[i]) return i;
    }
    ADD_FAILURE() << t;
    return 0;
  }

  double Streams(int i) const {
    return Metric(replicas_[i]->metrics_port(), "trajpred_stream_streams_total");
  }

  // trajpred-client replay of `csv` in lockstep, packed, with `args`; its exit code and output.
  std::pair<int, std::string> Replay(const std::string& csv, const std::string& args) const {
    const std::string command = std::string(TRAJPRED_CLIENT_BINARY) + " replay --ngsim " + *dir_ +
                                "/" + csv + " --rate lockstep --wire packed --target=" + target_ +
                                " " + args;
    int code = -1;
    std::string out = RunCommand(command, &code);
    return {code, out};
  }

  static std::string* dir_;
  std::vector<std::unique_ptr<ServerProcess>> replicas_;
  std::vector<std::string> addresses_;
  std::string target_;
};

std::string* SectionsTest::dir_ = nullptr;

TEST_F(SectionsTest, ThreeSectionsOverThreeReplicasAnswerAsOneStreamAndSurviveAKilledReplica) {
  // The reference: one stream over the whole corridor.
  const auto [one_code, one_out] = Replay("corridor.csv", "--out " + *dir_ + "/one.csv");
  ASSERT_EQ(one_code, 0) << one_out;
  const std::map<Key, client::PredictionRow> one = ReadRows(*dir_ + "/one.csv");
  // The model answers the complete scenes from the first frame with 3 s of history on.
  ASSERT_GT(one.size(), static_cast<size_t>(kPerLane * (kLastFrame + 1 - kHistoryFrames)));

  std::vector<double> before;
  for (int i = 0; i < kReplicas; ++i) before.push_back(Streams(i));
  const auto [three_code, three_out] =
      Replay("corridor.csv", "--sections=3 --shuffle_seed=4 --out " + *dir_ + "/three.csv");
  ASSERT_EQ(three_code, 0) << three_out;
  EXPECT_THAT(three_out, ::testing::HasSubstr("halo check: 0 of 375000 vehicle-frames"));
  EXPECT_THAT(three_out, ::testing::HasSubstr("frames answered by only some sections 0"));
  for (int i = 0; i < kReplicas; ++i) {
    EXPECT_EQ(Streams(i) - before[i], 1) << "each section on a replica of its own:\n" << three_out;
  }
  const std::map<Key, client::PredictionRow> three = ReadRows(*dir_ + "/three.csv");
  ASSERT_EQ(three.size(), one.size()) << three_out;
  int64_t differ = 0;
  for (const auto& [key, row] : one) {
    const auto it = three.find(key);
    differ += it == three.end() || !Same(it->second, row);
  }
  EXPECT_EQ(differ, 0) << "of " << one.size() << " answers";

  // Again, with section 1's replica SIGKILLed once it has answered 35 frames.
  const int victim = ReplicaAt(4, 1);
  const double predicted =
      Metric(replicas_[victim]->metrics_port(), "trajpred_stream_frames_predicted_total");
  auto killed_run = std::async(std::launch::async, [&] {
    return Replay("corridor.csv", "--sections=3 --shuffle_seed=4 --out " + *dir_ + "/killed.csv");
  });
  ASSERT_TRUE(Eventually([&] {
    return Metric(replicas_[victim]->metrics_port(), "trajpred_stream_frames_predicted_total") >=
           predicted + 35;
  })) << "section 1's replica did not answer 35 frames";
  replicas_[victim]->Signal(SIGKILL);
  replicas_[victim]->Wait(30);
  const auto [killed_code, killed_out] = killed_run.get();
  ASSERT_EQ(killed_code, 0) << killed_out;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(
      killed_out, m,
      std::regex(R"(section 1's stream ended after frame (\d+) \(.*\): (\d+) frames lost.*)"
                 R"(predictions resumed at frame (\d+),)")))
      << killed_out;
  const int64_t after = std::stoll(m[1]);
  const int64_t lost = std::stoll(m[2]);
  const int64_t resumed = std::stoll(m[3]);
  EXPECT_LE(lost, 1) << "lockstep has at most one frame in flight:\n" << killed_out;
  const int64_t restart = after + lost + 1;  // section 1's first frame on the new replica
  EXPECT_EQ(resumed, restart + kHistoryFrames) << killed_out;
  ASSERT_LE(restart + kHistoryFrames, kLastFrame) << "the break came too late to see the resume";
  EXPECT_THAT(killed_out, ::testing::HasSubstr("reconnects 1,"));

  // Who owns each vehicle at each frame, as the client cut it.
  client::ReplayInput input;
  input.ngsim = *dir_ + "/corridor.csv";
  absl::StatusOr<TrackFile> file = client::ReadReplayInput(input);
  ASSERT_TRUE(file.ok()) << file.status();
  const FrameIndex frames(file->recordings.at(0));
  absl::StatusOr<client::SectionPlan> plan =
      client::SectionPlan::ForFrames(frames, {0, kLastFrame}, 3, client::kDefaultHaloMetres);
  ASSERT_TRUE(plan.ok()) << plan.status();
  const std::map<Key, client::PredictionRow> killed = ReadRows(*dir_ + "/killed.csv");
  int64_t exact = 0, absent = 0, wrong = 0;
  for (const auto& [key, row] : one) {
    const auto [frame, vehicle] = key;
    const int i = frames.Find(static_cast<int32_t>(frame), static_cast<int32_t>(vehicle));
    ASSERT_GE(i, 0);
    const int owner = plan->Owner(frames.at(static_cast<int32_t>(frame))[i].y * kMetresPerFoot);
    const bool gap = owner == 1 && frame > after && frame < restart + kHistoryFrames;
    const auto it = killed.find(key);
    if (gap) {
      absent += it == killed.end();
      wrong += it != killed.end();
    } else {
      exact += it != killed.end() && Same(it->second, row);
      wrong += it == killed.end() || !Same(it->second, row);
    }
  }
  EXPECT_EQ(wrong, 0) << exact << " exact, " << absent << " absent as expected";
  EXPECT_GT(absent, 0);
  EXPECT_EQ(killed.size(), static_cast<size_t>(exact)) << "answers the single stream did not give";
}

TEST_F(SectionsTest, SeparateClientsStreamsSpreadOverTheReplicas) {
  // Seeds whose orders put each replica first twice (the order depends only on the seed and the
  // number of replicas).
  const std::vector<uint64_t> seeds = {0, 1, 3, 5, 6, 7};
  std::vector<double> expected(kReplicas, 0), before;
  for (uint64_t seed : seeds) ++expected[ReplicaAt(seed, 0)];
  for (int i = 0; i < kReplicas; ++i) {
    ASSERT_EQ(expected[i], 2) << "replica " << i;
    before.push_back(Streams(i));
  }
  for (uint64_t seed : seeds) {
    const auto [code, out] = Replay("small.csv", "--shuffle_seed=" + std::to_string(seed));
    ASSERT_EQ(code, 0) << out;
    EXPECT_THAT(out, ::testing::HasSubstr("--shuffle_seed=" + std::to_string(seed)));
  }
  for (int i = 0; i < kReplicas; ++i) {
    EXPECT_EQ(Streams(i) - before[i], expected[i]) << "replica " << i;
  }
}

}  // namespace
}  // namespace trajpred::testing
