// The real trajpred-load binary: in-process (the model alone), closed and open loop against the
// real server, and its command line (flags, range checks, --version).
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/server/server_process.h"
#include "util/version.h"

namespace trajpred::testing {
namespace {

using ::testing::HasSubstr;

std::string RunLoad(const std::string& args, int* code) {
  return RunCommand(std::string(TRAJPRED_LOAD_BINARY) + " " + args, code);
}

// The JSON report of a run that must succeed.
nlohmann::json RunLoadJson(const std::string& args) {
  int code = -1;
  const std::string out = RunLoad("--json --warmup=0s --duration=500ms " + args, &code);
  EXPECT_EQ(code, 0) << out;
  // stderr is folded in; the report is the last line.
  const size_t start = out.rfind('\n', out.size() - 2);
  return nlohmann::json::parse(out.substr(start == std::string::npos ? 0 : start + 1));
}

TEST(LoadCliTest, InProcessRunsTheModelWithoutAServer) {
  const std::string dir = MakeTempDir("load");
  WriteFile(dir + "/m.safetensors", ModelBytes(Architecture::kCnnLstm, 9));
  nlohmann::json j =
      RunLoadJson("--inprocess=" + dir + "/m.safetensors --mode=batch --batch=8 --distinct=4");
  EXPECT_EQ(j["target"], "inprocess");
  EXPECT_EQ(j["batch"], 8);
  EXPECT_GT(j["ok"].get<int64_t>(), 0);
  EXPECT_EQ(j["ok"], j["calls"]);
  EXPECT_TRUE(j["errors"].empty()) << j.dump();
  nlohmann::json packed =
      RunLoadJson("--inprocess=" + dir + "/m.safetensors --mode=batch --batch=8 --wire=packed");
  EXPECT_EQ(packed["wire"], "packed");
  EXPECT_EQ(packed["ok"], packed["calls"]);
}

TEST(LoadCliTest, ClosedAndOpenLoopAgainstTheServer) {
  const std::string dir = MakeTempDir("load");
  WriteFile(dir + "/m.safetensors", ModelBytes(Architecture::kCnnLstm, 9));
  ServerProcess server({"--model", "m=" + dir + "/m.safetensors"});
  nlohmann::json closed = RunLoadJson("--target=" + server.target() + " --concurrency=2");
  EXPECT_EQ(closed["target"], server.target());
  EXPECT_EQ(closed["concurrency"], 2);
  EXPECT_GT(closed["ok"].get<int64_t>(), 0);
  EXPECT_TRUE(closed["errors"].empty()) << closed.dump();
  EXPECT_EQ(closed["wire"], "typed");
  for (const char* mode : {"predict", "batch --batch=16"}) {
    nlohmann::json packed = RunLoadJson("--target=" + server.target() +
                                        " --wire=packed --mode=" + mode + " --concurrency=2");
    EXPECT_EQ(packed["wire"], "packed");
    EXPECT_GT(packed["ok"].get<int64_t>(), 0) << mode;
    EXPECT_TRUE(packed["errors"].empty()) << packed.dump();
  }
  nlohmann::json open = RunLoadJson("--target=" + server.target() + " --rate=100");
  EXPECT_EQ(open["rate"], 100.0);
  EXPECT_GT(open["ok"].get<int64_t>(), 0);
  EXPECT_TRUE(open["errors"].empty()) << open.dump();
  // Calls for a model the server does not hold fail, counted by their gRPC name.
  int code = -1;
  const std::string out = RunLoad(
      "--json --warmup=0s --duration=300ms --model=nope --target=" + server.target(), &code);
  EXPECT_EQ(code, 1) << out;
  EXPECT_THAT(out, HasSubstr("\"errors\":{\"NOT_FOUND\":")) << out;
}

TEST(LoadCliTest, HelpListsItsFlagsAndVersionPrintsTheVersionLine) {
  int code = -1;
  const std::string help = RunLoad("--help", &code);
  EXPECT_EQ(code, 0);
  for (const char* flag : {"--mode", "--batch", "--concurrency", "--rate", "--duration", "--warmup",
                           "--channels", "--inprocess", "--wire", "--target", "--timeout"}) {
    EXPECT_THAT(help, HasSubstr(std::string("\n  ") + flag + " ")) << flag;
  }
  EXPECT_EQ(RunLoad("--version", &code), VersionLine("trajpred-load") + "\n");
  EXPECT_EQ(code, 0);
}

TEST(LoadCliTest, BadValuesAreUsageErrorsNamingTheFlag) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"--concurrency=2147483648", "--concurrency=2147483648: "},
      {"--concurrency=0", "--concurrency must be between 1 and 4096, got 0"},
      {"--batch=0 --mode=batch", "--batch must be between 1 and 65536, got 0"},
      {"--distinct=-3", "--distinct must be between 1 and 65536, got -3"},
      {"--mode=batch --batch=1024 --distinct=1024", "1048576 scenes; at most 65536"},
      {"--channels=0", "--channels must be between 1 and 1024, got 0"},
      {"--rate=nan", "--rate must be 0 (closed loop) or from 0.01 to 1000000 calls/s, got nan"},
      {"--rate=-1", "--rate must be 0 (closed loop) or from 0.01 to 1000000 calls/s, got -1"},
      {"--rate=1e-300", "--rate must be 0 (closed loop) or from 0.01 to 1000000 calls/s"},
      {"--rate=2e6", "--rate must be 0 (closed loop) or from 0.01 to 1000000 calls/s, got 2e+06"},
      {"--duration=0s", "--duration must be positive and at most 24h, got 0"},
      {"--duration=10", "--duration=10: "},
      {"--warmup=-1s", "--warmup must be between 0s and 24h, got -1s"},
      {"--mode=stream", "--mode must be predict or batch, got 'stream'"},
      {"--wire=json", "--wire must be typed or packed, got 'json'"},
      {"--timeout=-5s", "--timeout must be a positive finite duration, got -5s"},
      {"--inprocess=m.safetensors --rate=10", "--inprocess runs closed loop only"},
      {"--inprocess=/nonexistent.safetensors", "--inprocess: "},
      {"--frames=1-2", "unknown flag --frames"},
      {"--json false", "takes no positional arguments, got 'false'"},
  };
  for (const auto& [args, message] : cases) {
    int code = -1;
    const std::string out = RunLoad(args, &code);
    EXPECT_EQ(code, 2) << args << ": " << out;
    EXPECT_THAT(out, HasSubstr(message)) << args;
  }
}

}  // namespace
}  // namespace trajpred::testing
