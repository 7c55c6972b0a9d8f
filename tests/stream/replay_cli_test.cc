// trajpred-client replay against the real server: the report on the shared chunk (with the
// offline pipeline's RMSE equal to the stream's) and flag errors.

#include <cstdio>
#include <filesystem>
#include <regex>
#include <string>
#include <utility>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/server/server_process.h"
#include "tests/server/test_models.h"

namespace trajpred::testing {
namespace {

using ::testing::HasSubstr;

const char kChunk[] = TRAJPRED_SHARED_DATA_DIR "/ngsim/us101-0750am-0805am-first65535.csv";

std::string RunClient(const std::string& args, int* code) {
  return RunCommand(std::string(TRAJPRED_CLIENT_BINARY) + " " + args, code);
}

TEST(ReplayCli, SharedChunkReportsRmseEqualToTheOfflinePipelines) {
  if (!std::filesystem::exists(kChunk))
    GTEST_SKIP() << "the shared NGSIM chunk is absent: " << kChunk;
  const std::string dir = MakeTempDir("replay");
  const std::string path = dir + "/m.safetensors";
  WriteFile(path, ModelBytes(Architecture::kCnnLstm, 3));
  ServerProcess server({"--model", "m=" + path});
  int code = -1;
  const std::string out =
      RunClient(std::string("replay --ngsim ") + kChunk + " --frames 8-200 --rate lockstep " +
                    "--fallback_model constant_velocity --offline_model " + path + " --target " +
                    server.target(),
                &code);
  ASSERT_EQ(code, 0) << out;
  EXPECT_THAT(out, HasSubstr("frames 8-200 (193 frames"));
  EXPECT_THAT(out, HasSubstr("results 193, skipped by the server 0, frame errors 0"));
  EXPECT_THAT(out, HasSubstr("per-frame latency (send -> result) ms: p50"));
  // The stream's model row and the offline pipeline's row: same count, same RMSE.
  std::smatch model, offline;
  ASSERT_TRUE(std::regex_search(out, model, std::regex(R"(\| model \| (\d+) \|([^\n]*))"))) << out;
  ASSERT_TRUE(std::regex_search(out, offline,
                                std::regex(R"(\| offline pieces, [^|]* \| (\d+) \|([^\n]*))")))
      << out;
  EXPECT_GT(std::stoi(model[1]), 0);
  EXPECT_EQ(model[1], offline[1]);
  EXPECT_EQ(model[2], offline[2]);
  EXPECT_THAT(out, HasSubstr("| fallback |"));
  std::filesystem::remove_all(dir);
}

// Checked before the file is read or a server is called: usage errors (exit 2) naming the flag.
TEST(ReplayCli, BadFlagsAreUsageErrorsNamingTheFlag) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"replay", "--ngsim FILE is required"},
      {"replay --ngsim=x.csv --rate fast",
       "--rate 'fast' is not 1x, Nx (N from 0.001 to 1000000), max or lockstep"},
      {"replay --ngsim=x.csv --rate=0x", "--rate '0x' is not 1x, Nx"},
      {"replay --ngsim=x.csv --rate=1e-300x", "--rate '1e-300x' is not 1x, Nx"},
      {"replay --ngsim=x.csv --rate=infx", "--rate 'infx' is not 1x, Nx"},
      {"replay --ngsim=x.csv --rate=nanx", "--rate 'nanx' is not 1x, Nx"},
      {"replay --ngsim=x.csv --frames 9-3", "--frames '9-3' is not A-B with A <= B"},
      {"replay --ngsim=x.csv --frames=8", "--frames '8' is not A-B with A <= B"},
      {"replay --ngsim=x.csv --period=-2", "--period must be >= 0, got -2"},
      {"replay --ngsim=x.csv --period=two", "--period=two: "},
      {"replay --ngsim=x.csv --tls_key=k.pem", "mTLS needs both --tls_cert and --tls_key"},
      {"replay --ngsim=x.csv --timeout=5s", "--timeout is not a flag of `trajpred-client replay`"},
      {"replay --ngsim=x.csv --generate=5", "--generate is not a flag of `trajpred-client replay`"},
      {"replay --ngsim=x.csv more.csv", "takes no positional arguments, got 'more.csv'"},
  };
  for (const auto& [args, message] : cases) {
    int code = -1;
    EXPECT_THAT(RunClient(args, &code), HasSubstr(message)) << args;
    EXPECT_EQ(code, 2) << args;
  }
}

TEST(ReplayCli, AnUnreadableFileOrAnEmptyRangeFailsNamingIt) {
  int code = -1;
  EXPECT_THAT(RunClient("replay --ngsim /nonexistent.csv", &code),
              HasSubstr("--ngsim: cannot open '/nonexistent.csv'"));
  EXPECT_EQ(code, 1);
  if (!std::filesystem::exists(kChunk)) GTEST_SKIP() << "the shared NGSIM chunk is absent";
  EXPECT_THAT(RunClient(std::string("replay --ngsim ") + kChunk + " --frames=900000-900010", &code),
              HasSubstr("--frames 900000-900010 selects no frame of the recording (frames "));
  EXPECT_EQ(code, 1);
  EXPECT_THAT(RunClient(std::string("replay --ngsim ") + kChunk + " --period=7", &code),
              HasSubstr("--period 7: the file holds 1 recording period(s)"));
  EXPECT_EQ(code, 1);
}

}  // namespace
}  // namespace trajpred::testing
