// The real trajpred-client binary against the real server: predict from the example scene (its
// JSON answer equals the in-process model), batch, info, health and its exit codes; and its
// command line: each command's --help, flags of other commands, bad values, --version; the TLS
// recipe of the docs, and the hint of both clients when TLS settings do not match the server's.
#include <sys/stat.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "client/scene_json.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "model/weights/model_file.h"
#include "model/weights/sha256.h"
#include "proto/codec/scene_codec.h"
#include "tests/server/server_process.h"
#include "util/version.h"

namespace trajpred::testing {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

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

  // The packed form prints the very same numbers.
  EXPECT_EQ(RunClient("predict --json --wire=packed --scene " + example + target, &code),
            predicted);
  EXPECT_EQ(code, 0);
  const std::string typed_batch = RunClient("batch --json --generate 20" + target, &code);
  EXPECT_EQ(code, 0);
  EXPECT_EQ(RunClient("batch --json --wire=packed --generate 20" + target, &code), typed_batch);
  EXPECT_EQ(code, 0);
  EXPECT_THAT(RunClient("predict --wire=json --scene " + example + target, &code),
              HasSubstr("--wire must be typed or packed, got 'json'"));
  EXPECT_EQ(code, 2);

  EXPECT_THAT(RunClient("info" + target, &code), HasSubstr("m (default): loaded"));
  EXPECT_EQ(code, 0);
  EXPECT_THAT(RunClient("batch --generate 20" + target, &code),
              HasSubstr("20 scenes, 20 predicted, 0 with errors"));
  EXPECT_EQ(code, 0);
  EXPECT_EQ(RunClient("health" + target, &code), "SERVING\n");
  EXPECT_EQ(code, 0);
  // Target URIs: a dns: name (round_robin over what it resolves to) and an ipv4: address.
  const std::string port = std::to_string(server.port());
  EXPECT_EQ(RunClient("health --target dns:///localhost:" + port, &code), "SERVING\n");
  EXPECT_EQ(code, 0);
  EXPECT_THAT(RunClient("info --lb_policy=round_robin --target ipv4:127.0.0.1:" + port, &code),
              HasSubstr("m (default): loaded"));
  EXPECT_EQ(code, 0);
  EXPECT_THAT(RunClient("predict --model nope --scene " + example + target, &code),
              HasSubstr("NOT_FOUND: no model named 'nope'"));
  EXPECT_EQ(code, 1);
  WriteFile(dir + "/bad.json", "{\"tracks\": [[[1, 2], [3]]]}");
  EXPECT_THAT(RunClient("predict --scene " + dir + "/bad.json" + target, &code),
              HasSubstr("slot 1 point 1: not [x, y] in metres"));
  EXPECT_EQ(code, 1);
}

// A directory aborted predict and batch (an uncaught std::ios_failure) and a FIFO blocked them
// forever; `timeout` bounds each run. No server is needed: the file is read first.
TEST(ClientCliTest, ADirectoryOrAFifoAsTheSceneFileIsRefusedNamingIt) {
  const std::string dir = MakeTempDir("client");
  const std::string fifo = dir + "/scenes.fifo";
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  for (const std::string& path : {dir, fifo}) {
    for (const char* command : {"predict --scene ", "batch --scenes "}) {
      int code = -1;
      const std::string out = RunCommand(absl::StrCat("timeout -k 5 20 ", TRAJPRED_CLIENT_BINARY,
                                                      " ", command, path, " --target 127.0.0.1:1"),
                                         &code);
      EXPECT_EQ(code, 1) << command << path << "\n" << out;
      EXPECT_THAT(out, HasSubstr("'" + path + "' is not a regular file")) << command << path;
    }
  }
  std::filesystem::remove_all(dir);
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

const std::vector<std::string> kConnectionFlags = {
    "--target",  "--lb_policy",       "--tls",        "--tls_ca", "--tls_cert",
    "--tls_key", "--tls_server_name", "--token_file", "--timeout"};

// The flag names a --help output lists: the "  --name" lines of its "flags:" section (up to the
// blank line before the notes on --version and --helpfull).
std::vector<std::string> ListedFlags(const std::string& help) {
  std::vector<std::string> names;
  const size_t begin = help.find("\nflags:\n");
  if (begin == std::string::npos) return names;
  const std::string section = help.substr(begin, help.find("\n\n", begin + 1) - begin);
  size_t at = 0;
  while ((at = section.find("\n  --", at)) != std::string::npos) {
    at += 3;
    names.push_back(section.substr(at, section.find_first_of(" \n", at) - at));
  }
  return names;
}

std::vector<std::string> WithConnection(std::vector<std::string> flags) {
  flags.insert(flags.end(), kConnectionFlags.begin(), kConnectionFlags.end());
  return flags;
}

TEST(ClientCliTest, EachCommandsHelpListsExactlyItsFlags) {
  const std::vector<std::pair<std::string, std::vector<std::string>>> commands = {
      {"predict", WithConnection({"--scene", "--ngsim", "--vehicle", "--frame", "--period",
                                  "--model", "--wire", "--json"})},
      {"batch",
       WithConnection({"--scenes", "--generate", "--seed", "--model", "--wire", "--json"})},
      {"info", WithConnection({"--model", "--json"})},
      {"list", WithConnection({"--json"})},
      {"health", WithConnection({"--service"})},
      {"example-scene", {"--seed"}},
  };
  for (const auto& [command, flags] : commands) {
    int code = -1;
    const std::string help = RunClient(command + " --help", &code);
    EXPECT_EQ(code, 0) << help;
    EXPECT_THAT(help, StartsWith("usage: trajpred-client " + command)) << help;
    EXPECT_EQ(ListedFlags(help), flags) << help;
  }
}

// Replay's flags were once missing from the help entirely.
TEST(ClientCliTest, TheCommandListShowsEveryCommandAndReplaysHelpListsItsFlags) {
  int code = -1;
  const std::string list = RunClient("--help", &code);
  EXPECT_EQ(code, 0);
  for (const char* command :
       {"predict", "batch", "info", "list", "health", "example-scene", "replay", "score"}) {
    EXPECT_THAT(list, HasSubstr(std::string("\n  ") + command + " ")) << list;
  }
  const std::string help = RunClient("replay --help", &code);
  EXPECT_EQ(code, 0);
  // No --timeout: the stream has no deadline.
  EXPECT_EQ(ListedFlags(help), std::vector<std::string>({"--ngsim",         "--sumo_fcd",
                                                         "--sumo_median_y", "--sumo_lane_width",
                                                         "--rate",          "--frames",
                                                         "--period",        "--location",
                                                         "--model",         "--fallback_model",
                                                         "--offline_model", "--out",
                                                         "--out_format",    "--progress",
                                                         "--reconnects",    "--wire",
                                                         "--sections",      "--halo_m",
                                                         "--shuffle_seed",  "--target",
                                                         "--lb_policy",     "--tls",
                                                         "--tls_ca",        "--tls_cert",
                                                         "--tls_key",       "--tls_server_name",
                                                         "--token_file"}))
      << help;
}

TEST(ClientCliTest, AFlagOfAnotherCommandIsRefusedNamingIt) {
  int code = -1;
  EXPECT_THAT(RunClient("predict --generate=3", &code),
              HasSubstr("--generate is not a flag of `trajpred-client predict`"));
  EXPECT_EQ(code, 2);
  EXPECT_THAT(RunClient("example-scene --target 127.0.0.1:1", &code),
              HasSubstr("--target is not a flag of `trajpred-client example-scene`"));
  EXPECT_EQ(code, 2);
  EXPECT_THAT(RunClient("health --rate=1x", &code),
              HasSubstr("--rate is not a flag of `trajpred-client health`"));
  EXPECT_EQ(code, 2);
  EXPECT_THAT(RunClient("predict --no_such_flag=1", &code),
              HasSubstr("unknown flag --no_such_flag"));
  EXPECT_EQ(code, 2);
  EXPECT_THAT(RunClient("frobnicate", &code), HasSubstr("unknown command 'frobnicate'"));
  EXPECT_EQ(code, 2);
}

// `info` said "reloads 1" of a model loaded once, at start; and it listed the metadata in the
// protobuf map's order, which differs from one answer to the next.
TEST(ClientCliTest, InfoCountsLoadsAndListsMetadataSorted) {
  const std::string dir = MakeTempDir("client_info");
  std::map<std::string, std::string> metadata;
  for (char c = 'a'; c <= 'p'; ++c) metadata[std::string("key_") + c] = std::string(1, c);
  WriteFile(dir + "/m.safetensors",
            SerializeModel(InitParams(Architecture::kCnnLstm, 1), metadata));
  ServerProcess server({"--model", "m=" + dir + "/m.safetensors"});
  const std::string target = " --target " + server.target();
  int code = -1;
  for (const std::string command : {"info", "list"}) {
    const std::string text = RunClient(command + target, &code);
    ASSERT_EQ(code, 0) << text;
    EXPECT_THAT(text, HasSubstr("  loads 1 (the first at start), reloads refused 0\n"));
    std::vector<std::string> keys;
    for (size_t at = text.find("  metadata "); at != std::string::npos;
         at = text.find("  metadata ", at + 1)) {
      keys.push_back(text.substr(at + 11, text.find(' ', at + 11) - at - 11));
    }
    EXPECT_GE(keys.size(), metadata.size()) << text;
    EXPECT_TRUE(std::is_sorted(keys.begin(), keys.end())) << text;
    // The JSON form keeps the keys in order too (nlohmann::json would sort them on parsing).
    const std::string json = RunClient(command + " --json" + target, &code);
    ASSERT_EQ(code, 0) << json;
    size_t previous = 0;
    for (const auto& [key, value] : metadata) {
      const size_t at = json.find("\"" + key + "\"");
      ASSERT_NE(at, std::string::npos) << json;
      EXPECT_GT(at, previous) << key << " out of order in " << json;
      previous = at;
    }
  }
}

// The openssl lines of docs/OPERATIONS.md's test-certificate recipe (its ```sh block that makes
// server.pem), continued lines joined.
std::vector<std::string> DocumentedOpensslLines() {
  std::ifstream in(std::string(TRAJPRED_SOURCE_DIR) + "/docs/OPERATIONS.md");
  std::vector<std::string> block, lines;
  bool inside = false;
  std::string pending;
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("```", 0) == 0) {
      if (inside) {
        for (const std::string& l : block) {
          if (l.find("-out server.pem") != std::string::npos) return lines;
        }
        block.clear();
        lines.clear();
      }
      inside = !inside && line == "```sh";
      continue;
    }
    if (!inside) continue;
    block.push_back(line);
    if (!line.empty() && line.back() == '\\') {
      pending += line.substr(0, line.size() - 1);
      continue;
    }
    pending += line;
    if (pending.rfind("openssl ", 0) == 0) lines.push_back(pending);
    pending.clear();
  }
  return {};
}

// A plaintext client refused by a TLS server, or a TLS client without a certificate refused by
// an mTLS server, got only "UNAVAILABLE: ... Socket closed"; the clients now say what to try.
// The certificates are made by the recipe docs/OPERATIONS.md gives, so that it is known to work.
TEST(ClientCliTest, TlsRecipeOfTheDocsWorksAndATlsMismatchSaysWhatToTry) {
  int code = -1;
  if (RunCommand("openssl version", &code).empty() || code != 0) GTEST_SKIP() << "no openssl CLI";
  const std::string dir = MakeTempDir("tls_recipe");
  const std::vector<std::string> recipe = DocumentedOpensslLines();
  ASSERT_GE(recipe.size(), 4u) << "no openssl recipe making server.pem in docs/OPERATIONS.md";
  for (const std::string& line : recipe) {
    const std::string out = RunCommand("cd " + dir + " && " + line, &code);
    ASSERT_EQ(code, 0) << line << "\n" << out;
  }
  EXPECT_THAT(
      RunCommand("openssl x509 -noout -ext subjectAltName -in " + dir + "/server.pem", &code),
      HasSubstr("IP Address:127.0.0.1"));
  WriteFile(dir + "/m.safetensors", ModelBytes(Architecture::kCnnLstm, 1));
  const std::string trust = " --tls_ca " + dir + "/server.pem";
  const std::string client_cert =
      " --tls_cert " + dir + "/client.pem --tls_key " + dir + "/client.key";
  {
    ServerProcess server({"--model", "m=" + dir + "/m.safetensors", "--tls_cert",
                          dir + "/server.pem", "--tls_key", dir + "/server.key"});
    const std::string target = " --target " + server.target();
    EXPECT_EQ(RunClient("health" + trust + target, &code), "SERVING\n");
    EXPECT_EQ(code, 0);
    std::string out = RunClient("info" + target, &code);
    EXPECT_THAT(out, HasSubstr("Socket closed"));
    EXPECT_THAT(out, HasSubstr("try --tls"));
    EXPECT_EQ(code, 1);
    out = RunCommand(std::string(TRAJPRED_LOAD_BINARY) +
                         " --warmup=0s --duration=300ms --concurrency=1" + target,
                     &code);
    EXPECT_THAT(out, HasSubstr("no call succeeded; if the server serves TLS, try --tls"));
    EXPECT_EQ(code, 1);
  }
  ServerProcess server({"--model", "m=" + dir + "/m.safetensors", "--tls_cert", dir + "/server.pem",
                        "--tls_key", dir + "/server.key", "--tls_client_ca", dir + "/ca.pem"});
  const std::string target = " --target " + server.target();
  EXPECT_EQ(RunClient("health" + trust + client_cert + target, &code), "SERVING\n");
  EXPECT_EQ(code, 0);
  const std::string out = RunClient("health" + trust + target, &code);
  EXPECT_THAT(out, HasSubstr("try --tls_cert"));
  EXPECT_EQ(code, 1);
}

TEST(ClientCliTest, VersionPrintsTheVersionLine) {
  int code = -1;
  EXPECT_EQ(RunClient("--version", &code), VersionLine("trajpred-client") + "\n");
  EXPECT_EQ(code, 0);
  EXPECT_THAT(VersionLine("trajpred-client"),
              StartsWith("trajpred-client " + std::string(ProjectVersion()) + " (commit "));
}

// Every check happens before any connection is attempted: no server is needed.
TEST(ClientCliTest, BadValuesAreUsageErrorsNamingTheFlag) {
  const std::string dir = MakeTempDir("client");
  WriteFile(dir + "/empty_token", "\n");
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"health --timeout=abc", "--timeout=abc: "},
      {"health --timeout=10", "(a duration has a unit: 10s, 500ms, 1m30s)"},
      {"health --timeout=0s", "--timeout must be a positive finite duration, got 0"},
      {"health --timeout=-1s", "--timeout must be a positive finite duration, got -1s"},
      {"health --timeout=inf", "--timeout must be a positive finite duration, got inf"},
      {"batch --generate=-1", "--generate must be between 1 and 65536, got -1"},
      {"batch --generate=70000", "--generate must be between 1 and 65536, got 70000"},
      {"batch --generate=many", "--generate=many: "},
      {"batch --seed=99999999999", "--seed=99999999999: "},
      {"batch", "needs either --scenes FILE.json or --generate N"},
      {"batch --generate=2 --scenes=x.json", "needs either --scenes FILE.json or --generate N"},
      {"predict", "needs either --scene FILE.json"},
      {"predict --scene=a.json --ngsim=b.csv", "needs either --scene FILE.json"},
      {"predict --ngsim=b.csv --vehicle=20", "--ngsim needs --vehicle ID and --frame F"},
      {"predict --scene=a.json --frame=3", "--vehicle, --frame and --period go with --ngsim"},
      {"predict --ngsim=b.csv --vehicle=20 --frame=3 --period=-1", "--period must be >= 0, got -1"},
      {"predict --ngsim=b.csv --vehicle=1.5 --frame=3", "--vehicle=1.5: "},
      {"predict --json false --scene=a.json", "takes no positional arguments, got 'false'"},
      {"health --tls_cert=c.pem", "mTLS needs both --tls_cert and --tls_key"},
      {"health --tls_ca=" + dir + "/absent.pem", "--tls_ca: "},
      {"health --token_file=" + dir + "/empty_token", "--token_file: the file is empty"},
      {"health --target=", "--target must not be empty"},
      {"health --lb_policy=random", "--lb_policy must be auto, round_robin or pick_first, got"},
  };
  for (const auto& [args, message] : cases) {
    int code = -1;
    const std::string out = RunClient(args, &code);
    EXPECT_EQ(code, 2) << args << ": " << out;
    EXPECT_THAT(out, HasSubstr(message)) << args;
  }
}

}  // namespace
}  // namespace trajpred::testing
