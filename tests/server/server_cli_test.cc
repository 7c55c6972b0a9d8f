// trajpred-server's command line, against the real binary: every mistake is a usage error (exit
// 2) naming the flag, before anything starts; a server that cannot start exits 1 saying why.
// Every run is bounded, so a server that wrongly starts fails the test, not hangs it.
#include <string>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/str_split.h"
#include "absl/time/time.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "model/kernels/isa.h"
#include "tests/harness/child_server.h"
#include "tests/server/server_process.h"
#include "tests/server/test_models.h"

namespace trajpred::testing {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

class ServerCliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = MakeTempDir("server_cli");
    model_ = dir_ + "/m.safetensors";
    WriteFile(model_, ModelBytes(Architecture::kVanillaLstm, 1));
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  // Runs the server to its exit (at most 20 s) with `flags`, words split at spaces, on free
  // ports (serving m=model_ unless `flags` name models); returns its output, and the exit code
  // in *code (-1 when it did not exit by itself).
  std::string Run(const std::string& flags, int* code) const {
    std::vector<std::string> args = {"--address=127.0.0.1:0", "--metrics_address="};
    if (flags.find("--model=") == std::string::npos) args.push_back("--model=m=" + model_);
    for (absl::string_view word : absl::StrSplit(flags, ' ', absl::SkipEmpty())) {
      args.emplace_back(word);
    }
    return RunServer(args, code);
  }
  static std::string RunServer(const std::vector<std::string>& args, int* code) {
    absl::StatusOr<ProcessExit> run = RunToExit(TRAJPRED_SERVER_BINARY, args, absl::Seconds(20));
    *code = run.ok() ? run->code : -1;
    return run.ok() ? run->output : std::string(run.status().message());
  }

  std::string dir_;
  std::string model_;
};

TEST_F(ServerCliTest, EveryBadFlagIsAUsageErrorNamingIt) {
  struct Case {
    std::string flags;
    const char* message;
  };
  const std::vector<Case> cases = {
      // int32 flags: these wrapped to negative values, and workers spun.
      {"--max_batch 2147483648", "--max_batch=2147483648: Illegal value"},
      {"--max_batch_scenes=2147483648", "--max_batch_scenes=2147483648: Illegal value"},
      {"--stream_max_streams=2147483648", "--stream_max_streams=2147483648: Illegal value"},
      {"--max_batch=0", "--max_batch must be between 1 and 65536, got 0"},
      {"--workers=-1", "--workers must be between 0 and 256, got -1"},
      {"--max_queued_scenes=0", "--max_queued_scenes must be between 1 and 16777216"},
      {"--max_message_bytes=100", "--max_message_bytes must be between 1024 and 2147483647"},
      {"--max_weights_bytes=100", "--max_weights_bytes must be between 1024 and 17179869184"},
      {"--stream_max_vehicles=0", "--stream_max_vehicles must be between 1 and 100000"},
      {"--stream_max_vehicles=100000",
       "--stream_max_vehicles=100000 needs --max_message_bytes of at least 20601058"},
      // Durations: NaN busy-looped the watcher.
      {"--reload_interval nan", "--reload_interval=nan: Illegal value"},
      {"--reload_interval=inf", "--reload_interval must be between 0 and 24h, got inf"},
      {"--reload_interval=-1s", "--reload_interval must be between 0 and 24h, got -1s"},
      {"--reload_interval=1", "--reload_interval=1: Illegal value"},
      {"--grace_period=2h", "--grace_period must be between 0 and 1h, got 2h"},
      {"--drain_delay=61m", "--drain_delay must be between 0 and 1h, got 1h1m"},
      {"--stream_forget_after=0", "--stream_forget_after must be more than 0"},
      {"--max_delay=5s", "--max_delay must be between 0 and 1s, got 5s"},
      // The typed flag: this value used to be read without its status checked.
      {"--reload_settle=abc", "--reload_settle=abc: Illegal value"},
      {"--reload_settle_ms=100", "unknown flag --reload_settle_ms"},
      {"--max_delay_us=200", "unknown flag --max_delay_us"},
      // This bound a random port.
      {"--address=:99999", "--address must be HOST:PORT with PORT in 0-65535"},
      {"--address=127.0.0.1:99999", "got '127.0.0.1:99999'"},
      {"--address=localhost", "--address must be HOST:PORT"},
      {"--metrics_address=127.0.0.1:70000", "--metrics_address must be HOST:PORT"},
      {"--model=nameonly", "--model entry 'nameonly' is not NAME=PATH"},
      {"--model=a=x --model=b=y", "--model is given twice: give one comma list"},
      {"--model=a=x,a=y", "--model names 'a' twice"},
      {"--model=", "--model names no model"},
      {"--default_model=other", "--default_model 'other' is not one of the --model names (m)"},
      {"--model_precision=m", "--model_precision entry 'm' is not NAME=PRECISION"},
      {"--model_precision=m=fp16",
       "--model_precision entry 'm=fp16': precision 'fp16' is not fp32 or bf16"},
      {"--model_precision=m=BF16", "precision 'BF16' is not fp32 or bf16"},
      {"--model_precision=other=bf16",
       "--model_precision names 'other', which is not one of the --model names"},
      {"--model_precision=m=bf16,m=fp32", "--model_precision names 'm' twice"},
      {"--log_format=xml", "--log_format is text or json, got 'xml'"},
      {"--inline_when_idle false", "takes no positional arguments, got 'false'"},
      {"--tls_key=" + dir_ + "/k.pem",
       "TLS needs both --tls_cert and --tls_key (got --tls_key alone)"},
      {"--no_such_flag=1", "unknown flag --no_such_flag"},
  };
  WriteFile(dir_ + "/k.pem", "-----BEGIN PRIVATE KEY-----\n");
  for (const Case& c : cases) {
    int code = 0;
    const std::string out = Run(c.flags, &code);
    EXPECT_EQ(code, 2) << c.flags << "\n" << out;
    EXPECT_THAT(out, HasSubstr(c.message)) << c.flags;
    EXPECT_THAT(out, Not(HasSubstr("serving"))) << c.flags;
  }
}

TEST_F(ServerCliTest, VersionAndHelp) {
  int code = 0;
  std::string out = RunServer({"--version"}, &code);
  EXPECT_EQ(code, 0);
  EXPECT_THAT(out, ::testing::StartsWith("trajpred-server "));
  EXPECT_THAT(out, HasSubstr("(commit "));
  out = RunServer({"--help"}, &code);
  EXPECT_EQ(code, 0);
  for (const char* line : {"usage: trajpred-server [flags]",
                           "--model (default: "
                           "cnn_lstm=models/cnn_lstm_sumo_finetuned_us101.safetensors,vanilla_lstm="
                           "models/vanilla_lstm_empty_slots_us101.safetensors)",
                           "--reload_interval (default: 1s)", "--reload_settle (default: 100ms)",
                           "--max_delay (default: 0)", "--grace_period (default: 10s)",
                           "--stream_forget_after (default: 1s)", "--max_batch (default: 64)"}) {
    EXPECT_THAT(out, HasSubstr(line));
  }
}

TEST_F(ServerCliTest, AServerThatCannotStartExitsOneSayingWhy) {
  int code = 0;
  const std::string port_file = dir_ + "/missing/ports";
  std::string out = Run("--port_file=" + port_file, &code);
  EXPECT_EQ(code, 1) << out;
  EXPECT_THAT(out, HasSubstr("startup_failed error=\"cannot write --port_file " + port_file));

  out = Run("--tls_cert=" + dir_ + "/none.pem --tls_key=" + dir_ + "/none.key", &code);
  EXPECT_EQ(code, 1) << out;
  EXPECT_THAT(out, HasSubstr("--tls_cert: "));
  EXPECT_THAT(out, HasSubstr("none.pem"));

  // Empty files would otherwise read as "no TLS" and serve plaintext.
  WriteFile(dir_ + "/empty.pem", "");
  out = Run("--tls_cert=" + dir_ + "/empty.pem --tls_key=" + dir_ + "/empty.pem", &code);
  EXPECT_EQ(code, 1) << out;
  EXPECT_THAT(out, HasSubstr("--tls_cert " + dir_ + "/empty.pem is empty"));
  EXPECT_THAT(out, Not(HasSubstr("serving")));

  WriteFile(dir_ + "/token", " \n");
  out = Run("--auth_token_file=" + dir_ + "/token", &code);
  EXPECT_EQ(code, 1) << out;
  EXPECT_THAT(out, HasSubstr("--auth_token_file " + dir_ + "/token holds no token"));

  // bf16 where the CPU cannot run it is an error, not fp32 answers under a bf16 configuration.
  if (!PrecisionSupported(Precision::kBf16)) {
    out = Run("--model_precision=m=bf16", &code);
    EXPECT_EQ(code, 1) << out;
    EXPECT_THAT(out, HasSubstr("--model_precision: model 'm' asks for bf16"));
    EXPECT_THAT(out, HasSubstr("AVX512_BF16"));
  }
}

// Abseil read flagfiles after the command line's checks: a --model given twice there (or there
// and on the command line) kept the last, so a listed model was not served; a flagfile that named
// itself grew without bound; --flagfile=/dev/zero read gigabytes and then the server started.
TEST_F(ServerCliTest, AFlagfileGetsTheCommandLinesChecks) {
  WriteFile(dir_ + "/twice.flags", "--model=a=" + model_ + "\n--model=b=" + model_ + "\n");
  WriteFile(dir_ + "/once.flags", "--model=a=" + model_ + "\n");
  WriteFile(dir_ + "/self.flags", "--flagfile=" + dir_ + "/self.flags\n");
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"--flagfile=" + dir_ + "/twice.flags",
       "--model in '" + dir_ + "/twice.flags' line 2 is given twice"},
      {"--flagfile=" + dir_ + "/once.flags --model=b=" + model_, "--model is given twice"},
      {"--flagfile=" + dir_ + "/self.flags", "flagfiles do not nest"},
      {"--flagfile=/dev/zero", "'/dev/zero' is not a regular file"},
  };
  for (const auto& [flags, message] : cases) {
    int code = 0;
    // -k: the self-including flagfile kept the server from heeding SIGTERM.
    const std::string out = RunCommand(std::string("timeout -k 5 20 ") + TRAJPRED_SERVER_BINARY +
                                           " --address=127.0.0.1:0 --metrics_address= " + flags,
                                       &code);
    EXPECT_EQ(code, 2) << flags << "\n" << out;
    EXPECT_THAT(out, HasSubstr(message)) << flags;
    EXPECT_THAT(out, Not(HasSubstr("serving"))) << flags;
  }

  WriteFile(dir_ + "/good.flags", "# both models\n--model=a=" + model_ + ",b=" + model_ + "\n");
  ServerProcess server({"--flagfile=" + dir_ + "/good.flags"});
  EXPECT_THAT(server.Log(), HasSubstr("model=a "));
  EXPECT_THAT(server.Log(), HasSubstr("model=b "));
}

// gRPC sets SO_REUSEPORT unless told not to: a second server on the same port then started and
// the kernel split the connections between the two.
TEST_F(ServerCliTest, ASecondServerOnATakenPortFailsToStart) {
  ServerProcess first({"--model=m=" + model_});
  const std::string address = "127.0.0.1:" + std::to_string(first.port());
  int code = 0;
  std::string out = Run("--address=" + address, &code);
  EXPECT_EQ(code, 1) << out;
  EXPECT_THAT(out, HasSubstr("cannot listen on " + address + ": address already in use"));

  const std::string metrics = "127.0.0.1:" + std::to_string(first.metrics_port());
  out = Run("--metrics_address=" + metrics, &code);
  EXPECT_EQ(code, 1) << out;
  EXPECT_THAT(out, HasSubstr("cannot serve metrics on " + metrics + ": address already in use"));
}

}  // namespace
}  // namespace trajpred::testing
