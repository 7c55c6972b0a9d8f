// Hot reload end to end: every way a weights file gets replaced, and files that must be refused,
// while clients keep calling. Zero calls may fail, and every answer must be the one the version
// it names gives.
#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <map>
#include <mutex>
#include <random>
#include <string>
#include <thread>

#include "client/generated_scenes.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "model/weights/sha256.h"
#include "proto/codec/scene_codec.h"
#include "tests/server/server_process.h"

namespace trajpred::testing {
namespace {

namespace fs = std::filesystem;
namespace v1 = trajpred::v1;
using ::testing::HasSubstr;

// The wire answers each known version must give for the load's scenes.
class Versions {
 public:
  explicit Versions(std::vector<v1::Scene> scenes) : scenes_(std::move(scenes)) {}
  // Registered before the file is written, so that no answer can precede its version.
  std::string Add(const std::string& bytes) {
    LoadedModel model = *LoadModelFromBytes(bytes);
    std::vector<v1::Trajectory> answers;
    for (const v1::Scene& scene : scenes_) {
      std::vector<float> in(kSceneFloats), out(kFutureFloats);
      api::EgoOrigin origin;
      EXPECT_FALSE(api::EncodeScene(scene, "scene", in.data(), &origin).has_value());
      EXPECT_TRUE(model.predictor->Predict(in, absl::MakeSpan(out)).ok());
      api::DecodeFuture(out.data(), origin, &answers.emplace_back());
    }
    std::lock_guard<std::mutex> lock(mu_);
    answers_[model.version] = std::move(answers);
    return model.version;
  }
  // "" when consistent, else what is wrong.
  std::string Check(const std::string& version, int scene, const v1::Trajectory& got) const {
    std::lock_guard<std::mutex> lock(mu_);
    auto it = answers_.find(version);
    if (it == answers_.end()) return "unknown version " + version;
    const v1::Trajectory& want = it->second[scene];
    if (got.points_size() != kFuturePoints) return "wrong point count";
    for (int i = 0; i < kFuturePoints; ++i) {
      if (std::fabs(got.points(i).x() - want.points(i).x()) > 1e-3 ||
          std::fabs(got.points(i).y() - want.points(i).y()) > 1e-3) {
        return "answer differs from version " + version.substr(0, 12);
      }
    }
    return "";
  }
  const std::vector<v1::Scene>& scenes() const { return scenes_; }

 private:
  const std::vector<v1::Scene> scenes_;
  mutable std::mutex mu_;
  std::map<std::string, std::vector<v1::Trajectory>> answers_;
};

// Clients calling Predict and BatchPredict until stopped, checking every answer.
class Load {
 public:
  Load(const ServerProcess& server, const Versions& versions) {
    for (int t = 0; t < 3; ++t) {
      threads_.emplace_back([this, &server, &versions, t] {
        auto stub = server.Stub();
        int i = 0;
        while (!stop_.load()) {
          const int k = (i++ + t) % static_cast<int>(versions.scenes().size());
          grpc::ClientContext ctx;
          ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
          if (t < 2) {
            v1::PredictRequest request;
            *request.mutable_scene() = versions.scenes()[k];
            v1::PredictResponse response;
            grpc::Status s = stub->Predict(&ctx, request, &response);
            Record(s, s.ok() ? versions.Check(response.model().version(), k, response.trajectory())
                             : "");
          } else {
            v1::BatchPredictRequest request;
            for (const v1::Scene& scene : versions.scenes()) *request.add_scenes() = scene;
            v1::BatchPredictResponse response;
            grpc::Status s = stub->BatchPredict(&ctx, request, &response);
            std::string wrong;
            for (int j = 0; s.ok() && j < response.results_size() && wrong.empty(); ++j) {
              wrong =
                  versions.Check(response.model().version(), j, response.results(j).trajectory());
            }
            Record(s, wrong);
          }
        }
      });
    }
  }
  ~Load() { Stop(); }
  void Stop() {
    stop_ = true;
    for (std::thread& t : threads_) {
      if (t.joinable()) t.join();
    }
  }
  int calls() const { return calls_.load(); }
  std::vector<std::string> problems() const {
    std::lock_guard<std::mutex> lock(mu_);
    return problems_;
  }

 private:
  void Record(const grpc::Status& s, const std::string& wrong) {
    calls_++;
    if (s.ok() && wrong.empty()) return;
    std::lock_guard<std::mutex> lock(mu_);
    if (problems_.size() < 20) {
      problems_.push_back(s.ok() ? wrong
                                 : std::to_string(s.error_code()) + " " + s.error_message());
    }
  }
  std::atomic<bool> stop_{false};
  std::atomic<int> calls_{0};
  mutable std::mutex mu_;
  std::vector<std::string> problems_;
  std::vector<std::thread> threads_;
};

v1::ModelInfo Info(const ServerProcess& server, const std::string& model = "") {
  auto stub = server.Stub();
  v1::GetModelInfoRequest request;
  request.set_model(model);
  v1::GetModelInfoResponse response;
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  EXPECT_TRUE(stub->GetModelInfo(&ctx, request, &response).ok());
  return response.info();
}

// Waits ≤ 15 s until `done` holds for the model's info ("": the default model).
template <typename Pred>
v1::ModelInfo WaitFor(const ServerProcess& server, Pred done, const char* what,
                      const std::string& model = "") {
  v1::ModelInfo info;
  for (int i = 0; i < 600; ++i) {
    info = Info(server, model);
    if (done(info)) return info;
    std::this_thread::sleep_for(std::chrono::milliseconds(25));
  }
  ADD_FAILURE() << "timed out waiting for " << what << "; info: " << info.DebugString()
                << "\nlog:\n"
                << server.Log();
  return info;
}

void WriteRaw(const std::string& path, const std::string& bytes, int flags) {
  int fd = open(path.c_str(), O_WRONLY | flags);
  ASSERT_GE(fd, 0) << path;
  ASSERT_EQ(write(fd, bytes.data(), bytes.size()), static_cast<ssize_t>(bytes.size()));
  close(fd);
}

std::vector<v1::Scene> LoadScenes() {
  std::mt19937_64 rng(21);
  std::vector<v1::Scene> scenes;
  for (int i = 0; i < 8; ++i) scenes.push_back(client::GenerateScene(rng, 5.0 + i, 200.0 + 30 * i));
  return scenes;
}

// The served path is a Kubernetes-ConfigMap-style symlink chain
// (model.safetensors → ..data/model.safetensors, ..data → a dated directory), so that every way
// of replacing the file is exercised through it.
TEST(ReloadTest, EveryReplacementIsPickedUpAndEveryBadFileRefusedUnderLoad) {
  const std::string dir = MakeTempDir("reload");
  fs::create_directories(dir + "/d1");
  const std::string path = dir + "/model.safetensors";
  const std::string real = dir + "/d1/model.safetensors";
  Versions versions(LoadScenes());
  std::string v = versions.Add(ModelBytes(Architecture::kCnnLstm, 1));
  WriteFile(real, ModelBytes(Architecture::kCnnLstm, 1));
  fs::create_directory_symlink("d1", dir + "/..data");
  fs::create_symlink("..data/model.safetensors", path);

  ServerProcess server({"--model", "m=" + path, "--reload_interval", "50ms", "--reload_settle",
                        "100ms", "--workers", "2"});
  ASSERT_EQ(Info(server).version(), v);
  Load load(server, versions);
  auto wait_version = [&](const std::string& want, const char* what) {
    return WaitFor(
        server, [&](const v1::ModelInfo& i) { return i.version() == want; }, what);
  };
  int64_t failures = 0;
  auto wait_refusal = [&](const char* what) {
    ++failures;
    v1::ModelInfo info = WaitFor(
        server, [&](const v1::ModelInfo& i) { return i.reload_failures() >= failures; }, what);
    EXPECT_EQ(info.version(), v) << what << ": the old weights keep serving";
    return info;
  };

  // 1. Atomic rename (what a careful deploy script does).
  const std::string two = ModelBytes(Architecture::kCnnLstm, 2);
  v = versions.Add(two);
  WriteFile(dir + "/d1/tmp", two);
  fs::rename(dir + "/d1/tmp", real);
  wait_version(v, "rename");

  // 2. In-place rewrite of the same inode (an editor saving over the file).
  const std::string three = ModelBytes(Architecture::kCnnLstm, 3);
  v = versions.Add(three);
  WriteRaw(real, three, 0);
  wait_version(v, "in-place rewrite");

  // 3. Truncate, then write slowly (cp): the half-written file is seen and refused, then the
  // complete one is loaded.
  const std::string four = ModelBytes(Architecture::kCnnLstm, 4);
  WriteRaw(real, four.substr(0, four.size() / 3), O_TRUNC);
  wait_refusal("a half-written file");
  v = versions.Add(four);
  {
    int fd = open(real.c_str(), O_WRONLY | O_APPEND);
    ASSERT_GE(fd, 0);
    const std::string rest = four.substr(four.size() / 3);
    ASSERT_EQ(write(fd, rest.data(), rest.size()), static_cast<ssize_t>(rest.size()));
    close(fd);
  }
  wait_version(v, "truncate-then-write");

  // 4. Files that must be refused: truncated, NaN weights, another architecture.
  const std::string five = ModelBytes(Architecture::kCnnLstm, 5);
  for (const std::string& bad : {five.substr(0, five.size() - 100), NanModelBytes(6),
                                 ModelBytes(Architecture::kFcLstm, 7)}) {
    WriteFile(dir + "/d1/tmp", bad);
    fs::rename(dir + "/d1/tmp", real);
    v1::ModelInfo info = wait_refusal("a bad file");
    EXPECT_FALSE(info.last_reload_error().empty());
  }
  EXPECT_THAT(Info(server).last_reload_error(), HasSubstr("architecture fc_lstm differs"));

  // 5. The ConfigMap swap: a new dated directory, ..data re-pointed atomically.
  fs::create_directories(dir + "/d2");
  const std::string six = ModelBytes(Architecture::kCnnLstm, 8);
  v = versions.Add(six);
  WriteFile(dir + "/d2/model.safetensors", six);
  fs::create_directory_symlink("d2", dir + "/..data_tmp");
  fs::rename(dir + "/..data_tmp", dir + "/..data");
  v1::ModelInfo info = wait_version(v, "symlink swap");
  EXPECT_EQ(info.reloads(), 5);
  EXPECT_EQ(info.reload_failures(), failures);

  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  load.Stop();
  EXPECT_GT(load.calls(), 50);
  EXPECT_THAT(load.problems(), ::testing::IsEmpty());
  const std::string metrics = HttpGet(server.metrics_port(), "/metrics");
  EXPECT_THAT(metrics, HasSubstr("trajpred_model_reloads_total{model=\"m\",result=\"ok\"} 5"));
  EXPECT_THAT(metrics, HasSubstr("trajpred_model_reloads_total{model=\"m\",result=\"refused\"} " +
                                 std::to_string(failures)));
  EXPECT_THAT(server.Log(), HasSubstr("model_refused"));
}

TEST(ReloadTest, FifosAndOversizeFilesAreRefusedUnreadAndBlockNeitherTheWatcherNorTheDrain) {
  const std::string dir = MakeTempDir("reload");
  const std::string a = dir + "/a.safetensors";
  const std::string b = dir + "/b.safetensors";
  ASSERT_EQ(mkfifo(a.c_str(), 0600), 0);  // no writer ever opens it
  const std::string good = ModelBytes(Architecture::kCnnLstm, 1);
  WriteFile(b, good);
  ServerProcess server({"--model", "a=" + a + ",b=" + b, "--default_model", "b",
                        "--reload_interval", "50ms", "--reload_settle", "0", "--grace_period", "1s",
                        "--max_weights_bytes", std::to_string(good.size())});
  v1::ModelInfo info = Info(server, "a");
  EXPECT_FALSE(info.loaded());
  EXPECT_THAT(info.last_reload_error(), HasSubstr("not a regular file"));
  EXPECT_EQ(Info(server).version(), Sha256Hex(good));

  // A FIFO renamed over the served file: refused, the old weights keep serving.
  ASSERT_EQ(mkfifo((dir + "/fifo").c_str(), 0600), 0);
  fs::rename(dir + "/fifo", b);
  info = WaitFor(
      server, [](const v1::ModelInfo& i) { return i.reload_failures() >= 1; }, "FIFO refusal");
  EXPECT_THAT(info.last_reload_error(), HasSubstr(b + ": not a regular file"));
  EXPECT_EQ(info.version(), Sha256Hex(good));
  // The watcher still serves every model: a good file for a is loaded.
  const std::string two = ModelBytes(Architecture::kCnnLstm, 2);
  WriteFile(dir + "/tmp", two);
  fs::rename(dir + "/tmp", a);
  WaitFor(
      server, [&](const v1::ModelInfo& i) { return i.version() == Sha256Hex(two); }, "a loaded",
      "a");
  // One byte over --max_weights_bytes: refused naming the flag.
  WriteFile(dir + "/tmp", good + " ");
  fs::rename(dir + "/tmp", b);
  info = WaitFor(
      server, [](const v1::ModelInfo& i) { return i.reload_failures() >= 2; }, "size refusal");
  EXPECT_THAT(info.last_reload_error(),
              HasSubstr(std::to_string(good.size() + 1) + " bytes is more than the limit of " +
                        std::to_string(good.size()) + " (--max_weights_bytes)"));
  EXPECT_EQ(info.version(), Sha256Hex(good));
  // Back to a FIFO, then the drain completes.
  ASSERT_EQ(mkfifo((dir + "/fifo").c_str(), 0600), 0);
  fs::rename(dir + "/fifo", b);
  WaitFor(
      server, [](const v1::ModelInfo& i) { return i.reload_failures() >= 3; }, "FIFO again");
  server.Signal(SIGTERM);
  EXPECT_EQ(server.Wait(20), 0) << server.Log();
}

TEST(ReloadTest, SighupReloadsAtOnceWithoutPolling) {
  const std::string dir = MakeTempDir("reload");
  const std::string path = dir + "/m.safetensors";
  WriteFile(path, ModelBytes(Architecture::kVanillaLstm, 1));
  ServerProcess server({"--model", "m=" + path, "--reload_interval", "0"});
  const std::string first = Info(server).version();
  const std::string two = ModelBytes(Architecture::kVanillaLstm, 2);
  WriteFile(path, two);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_EQ(Info(server).version(), first) << "no polling with --reload_interval 0";
  server.Signal(SIGHUP);
  WaitFor(
      server, [&](const v1::ModelInfo& i) { return i.version() == Sha256Hex(two); }, "SIGHUP");
}

}  // namespace
}  // namespace trajpred::testing
