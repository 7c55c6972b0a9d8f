// The real trajpred-client binary against the real server: predict from the example scene (its
// JSON answer equals the in-process model), batch, info, health and its exit codes.
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>

#include "client/scene_json.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "model/weights/model_file.h"
#include "model/weights/sha256.h"
#include "proto/codec/scene_codec.h"
#include "tests/server/server_process.h"

namespace trajpred::testing {
namespace {

using ::testing::HasSubstr;

// Runs the client; its stdout, and its exit code in *code.
std::string RunClient(const std::string& args, int* code) {
  return RunCommand(std::string(TRAJPRED_CLIENT_BINARY) + " " + args, code);
}

TEST(ClientCliTest, PredictInfoBatchAndHealth) {
  const std::string dir = MakeTempDir("client");
  const std::string bytes = ModelBytes(Architecture::kCnnLstm, 9);
  WriteFile(dir + "/m.safetensors", bytes);
  ServerProcess server({"--model", "m=" + dir + "/m.safetensors"});
  const std::string target = " --target " + server.target();
  const std::string example = std::string(TRAJPRED_SOURCE_DIR) + "/examples/scene.json";
  int code = -1;

  const std::string predicted = RunClient("predict --json --scene " + example + target, &code);
  ASSERT_EQ(code, 0) << predicted;
  nlohmann::json j = nlohmann::json::parse(predicted);
  EXPECT_EQ(j["version"], Sha256Hex(bytes));
  // The same scene through the model in this process.
  absl::StatusOr<std::vector<trajpred::v1::Scene>> scenes = client::ReadScenesJson(example);
  ASSERT_TRUE(scenes.ok());
  std::vector<float> in(kSceneFloats), out(kFutureFloats);
  api::EgoOrigin origin;
  ASSERT_FALSE(api::EncodeScene(scenes->front(), "scene", in.data(), &origin).has_value());
  ASSERT_TRUE(LoadModelFromBytes(bytes)->predictor->Predict(in, absl::MakeSpan(out)).ok());
  trajpred::v1::Trajectory want;
  api::DecodeFuture(out.data(), origin, &want);
  ASSERT_EQ(j["trajectory"].size(), 10u);
  for (int i = 0; i < 10; ++i) {
    EXPECT_NEAR(j["trajectory"][i][0].get<double>(), want.points(i).x(), 1e-3);
    EXPECT_NEAR(j["trajectory"][i][1].get<double>(), want.points(i).y(), 1e-3);
  }

  EXPECT_THAT(RunClient("info" + target, &code), HasSubstr("m (default): loaded"));
  EXPECT_EQ(code, 0);
  EXPECT_THAT(RunClient("batch --generate 20" + target, &code),
              HasSubstr("20 scenes, 20 predicted, 0 with errors"));
  EXPECT_EQ(code, 0);
  EXPECT_EQ(RunClient("health" + target, &code), "SERVING\n");
  EXPECT_EQ(code, 0);
  EXPECT_THAT(RunClient("predict --model nope --scene " + example + target, &code),
              HasSubstr("NOT_FOUND: no model named 'nope'"));
  EXPECT_EQ(code, 1);
  WriteFile(dir + "/bad.json", "{\"tracks\": [[[1, 2], [3]]]}");
  EXPECT_THAT(RunClient("predict --scene " + dir + "/bad.json" + target, &code),
              HasSubstr("slot 1 point 1: not [x, y] in metres"));
  EXPECT_EQ(code, 1);
}

// A scene built from the shared US-101 chunk by the NGSIM pipeline; the printed truth is the
// file's own rows (vehicle 20: Local_X/Local_Y at frame 250 = t + 5 s, in metres).
TEST(ClientCliTest, PredictFromAnNgsimFileShowsTheRecordedFuture) {
  const std::string chunk =
      std::string(TRAJPRED_SHARED_DATA_DIR) + "/ngsim/us101-0750am-0805am-first65535.csv";
  if (!std::ifstream(chunk)) GTEST_SKIP() << "the shared NGSIM chunk is absent: " << chunk;
  const std::string dir = MakeTempDir("client");
  WriteFile(dir + "/m.safetensors", ModelBytes(Architecture::kCnnLstm, 9));
  ServerProcess server({"--model", "m=" + dir + "/m.safetensors"});
  int code = -1;
  const std::string out = RunClient(
      "predict --json --ngsim " + chunk + " --vehicle 20 --frame 200 --target " + server.target(),
      &code);
  ASSERT_EQ(code, 0) << out;
  nlohmann::json j = nlohmann::json::parse(out);
  ASSERT_EQ(j["truth"].size(), 10u);
  EXPECT_NEAR(j["truth"][9][0].get<double>(), 8.98611, 1e-3);
  EXPECT_NEAR(j["truth"][9][1].get<double>(), 261.418, 1e-3);
  EXPECT_EQ(j["trajectory"].size(), 10u);
  EXPECT_THAT(
      RunClient(
          "predict --ngsim " + chunk + " --vehicle 100 --frame 600 --target " + server.target(),
          &code),
      HasSubstr("no scene for vehicle 100 at frame 600: one of its eight neighbours is missing"));
  EXPECT_EQ(code, 1);
}

TEST(ClientCliTest, HealthIsNotServingWithoutWeights) {
  const std::string dir = MakeTempDir("client");
  ServerProcess server({"--model", "m=" + dir + "/absent.safetensors"});
  int code = -1;
  EXPECT_EQ(RunClient("health --target " + server.target(), &code), "NOT_SERVING\n");
  EXPECT_EQ(code, 1);
}

}  // namespace
}  // namespace trajpred::testing
