// The registry in-process (runs under TSan): loads, swaps, refusals, and readers racing reloads.
#include "server/model_registry.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <future>
#include <map>
#include <mutex>
#include <thread>

#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "model/weights/sha256.h"
#include "tests/server/test_models.h"

namespace trajpred::server {
namespace {

using ::testing::HasSubstr;
using trajpred::testing::CanaryFuture;
using trajpred::testing::MakeTempDir;
using trajpred::testing::ModelBytes;
using trajpred::testing::NanModelBytes;
using trajpred::testing::WriteFile;

class Recorder : public ReloadListener {
 public:
  void OnLoaded(const ServedModel& model, const ServedModel*) override {
    std::lock_guard<std::mutex> lock(mu_);
    loaded.push_back(model.model.version);
  }
  void OnRefused(absl::string_view, absl::string_view, const absl::Status& why) override {
    std::lock_guard<std::mutex> lock(mu_);
    refused.push_back(std::string(why.message()));
  }
  std::mutex mu_;
  std::vector<std::string> loaded;
  std::vector<std::string> refused;
};

ModelRegistry::Options NoSettle() {
  ModelRegistry::Options o;
  o.settle = absl::ZeroDuration();
  return o;
}

void AtomicWrite(const std::string& path, const std::string& bytes) {
  WriteFile(path + ".tmp", bytes);
  ASSERT_EQ(std::rename((path + ".tmp").c_str(), path.c_str()), 0);
}

TEST(ModelRegistryTest, UnknownUnloadedAndLoadedModels) {
  const std::string dir = MakeTempDir("registry");
  Recorder recorder;
  ModelRegistry registry(NoSettle(), &recorder);
  EXPECT_EQ(registry.Get("").status().code(), absl::StatusCode::kUnavailable);
  ASSERT_TRUE(registry.Add("a", dir + "/a.safetensors").ok());
  ASSERT_TRUE(registry.Add("b", dir + "/b.safetensors").ok());
  EXPECT_FALSE(registry.Add("a", dir + "/x").ok());
  EXPECT_FALSE(registry.SetDefault("zzz").ok());
  EXPECT_EQ(registry.Get("zzz").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(registry.Get("").status().code(), absl::StatusCode::kUnavailable);
  EXPECT_FALSE(registry.DefaultReady());

  registry.Poll();  // both missing: reported once each
  registry.Poll();
  EXPECT_EQ(recorder.refused.size(), 2u);
  EXPECT_THAT(registry.Get("a").status().message(), HasSubstr("No such file"));

  const std::string bytes = ModelBytes(Architecture::kVanillaLstm, 3);
  WriteFile(dir + "/a.safetensors", bytes);
  EXPECT_EQ(registry.Poll(), 1);
  EXPECT_TRUE(registry.DefaultReady());
  absl::StatusOr<std::shared_ptr<const ServedModel>> a = registry.Get("");
  ASSERT_TRUE(a.ok());
  EXPECT_EQ((*a)->name, "a");
  EXPECT_EQ((*a)->model.version, Sha256Hex(bytes));
  EXPECT_EQ(registry.Poll(), 0);  // nothing changed
  ASSERT_TRUE(registry.SetDefault("b").ok());
  EXPECT_FALSE(registry.DefaultReady());
}

// constant_velocity is always there for those who ask for a built-in, and only for them; an
// entry of that name takes its place, loaded or not.
TEST(ModelRegistryTest, TheBuiltInConstantVelocityStandsInOnlyForAMissingEntry) {
  const std::string dir = MakeTempDir("registry");
  ModelRegistry registry(NoSettle(), nullptr);
  ASSERT_TRUE(registry.Add("a", dir + "/a.safetensors").ok());
  WriteFile(dir + "/a.safetensors", ModelBytes(Architecture::kCnnLstm, 3));
  ASSERT_EQ(registry.Poll(), 1);
  EXPECT_EQ(registry.Get("constant_velocity").status().code(), absl::StatusCode::kNotFound);
  absl::StatusOr<std::shared_ptr<const ServedModel>> cv =
      registry.GetOrBuiltIn("constant_velocity");
  ASSERT_TRUE(cv.ok()) << cv.status();
  EXPECT_EQ((*cv)->name, "constant_velocity");
  EXPECT_EQ((*cv)->source_path, "(built in)");
  EXPECT_EQ((*cv)->model.version, "builtin");
  EXPECT_EQ((*cv)->model.architecture, Architecture::kConstantVelocity);
  // The ego's last 0.2 s step, held: the canary scene's future is finite and moves.
  const std::vector<float> scene = CanaryScene();
  std::vector<float> future(kFutureFloats);
  ASSERT_TRUE((*cv)->model.predictor->Predict(scene, absl::MakeSpan(future)).ok());
  EXPECT_NE(future[FutureIndex(kFuturePoints - 1, 1)], 0.0f);
  // Not an entry: not listed, not a default, and every other name is as Get has it.
  ASSERT_EQ(registry.List().size(), 1u);
  EXPECT_EQ(registry.List()[0].name, "a");
  EXPECT_FALSE(registry.SetDefault("constant_velocity").ok());
  EXPECT_EQ(registry.GetOrBuiltIn("zzz").status().code(), absl::StatusCode::kNotFound);
  ASSERT_TRUE(registry.GetOrBuiltIn("").ok());
  EXPECT_EQ((*registry.GetOrBuiltIn(""))->name, "a");

  // An entry named constant_velocity is served instead, and while it has no weights, nothing is.
  ASSERT_TRUE(registry.Add("constant_velocity", dir + "/cv.safetensors").ok());
  EXPECT_EQ(registry.GetOrBuiltIn("constant_velocity").status().code(),
            absl::StatusCode::kUnavailable);
  WriteFile(dir + "/cv.safetensors", ModelBytes(Architecture::kVanillaLstm, 4));
  ASSERT_EQ(registry.Poll(), 1);
  cv = registry.GetOrBuiltIn("constant_velocity");
  ASSERT_TRUE(cv.ok()) << cv.status();
  EXPECT_EQ((*cv)->model.architecture, Architecture::kVanillaLstm);
  EXPECT_EQ((*cv)->source_path, dir + "/cv.safetensors");
}

TEST(ModelRegistryTest, RefusedFilesKeepTheOldModelAndAreNotRejudged) {
  const std::string dir = MakeTempDir("registry");
  const std::string path = dir + "/m.safetensors";
  Recorder recorder;
  ModelRegistry registry(NoSettle(), &recorder);
  ASSERT_TRUE(registry.Add("m", path).ok());
  const std::string good = ModelBytes(Architecture::kCnnLstm, 1);
  AtomicWrite(path, good);
  ASSERT_EQ(registry.Poll(), 1);

  struct Bad {
    std::string bytes;
    std::string why;
  };
  const std::vector<Bad> bad = {
      {good.substr(0, good.size() / 2), "m.safetensors"},
      {NanModelBytes(2), "not finite"},
      {ModelBytes(Architecture::kFcLstm, 3),
       "architecture fc_lstm differs from the served cnn_lstm"},
      {"not a model at all", "m.safetensors"},
  };
  int64_t failures = 0;
  for (const Bad& b : bad) {
    AtomicWrite(path, b.bytes);
    EXPECT_EQ(registry.Poll(), 0);
    EXPECT_EQ(registry.Poll(), 0);  // the same bytes are not judged twice
    absl::StatusOr<ModelStatus> status = registry.Status("m");
    ASSERT_TRUE(status.ok());
    EXPECT_EQ(status->reload_failures, ++failures);
    EXPECT_THAT(status->last_error, HasSubstr(b.why));
    EXPECT_EQ(status->current->model.version, Sha256Hex(good)) << "the old model keeps serving";
  }
  const std::string next = ModelBytes(Architecture::kCnnLstm, 4);
  AtomicWrite(path, next);
  EXPECT_EQ(registry.Poll(), 1) << "watching goes on after refusals";
  EXPECT_EQ((*registry.Get("m"))->model.version, Sha256Hex(next));
  EXPECT_EQ(recorder.loaded.size(), 2u);
  EXPECT_EQ(recorder.refused.size(), bad.size());
}

// Polls aside, bounded: a poll blocked on a FIFO is failed and unblocked by opening writers.
int PollBounded(ModelRegistry& registry, const std::vector<std::string>& fifos) {
  std::future<int> poll = std::async(std::launch::async, [&] { return registry.Poll(); });
  while (poll.wait_for(std::chrono::seconds(10)) != std::future_status::ready) {
    ADD_FAILURE() << "a poll blocked on a FIFO";
    for (const std::string& fifo : fifos) {
      const int unblock = open(fifo.c_str(), O_WRONLY | O_NONBLOCK);
      if (unblock >= 0) close(unblock);
    }
  }
  return poll.get();
}

TEST(ModelRegistryTest, AFifoIsRefusedUnreadAtStartAndOverAServedFile) {
  const std::string dir = MakeTempDir("registry");
  const std::string fifo = dir + "/a.safetensors";
  const std::string served = dir + "/b.safetensors";
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  const std::string good = ModelBytes(Architecture::kCnnLstm, 1);
  WriteFile(served, good);
  Recorder recorder;
  ModelRegistry registry(NoSettle(), &recorder);
  ASSERT_TRUE(registry.Add("a", fifo).ok());
  ASSERT_TRUE(registry.Add("b", served).ok());
  EXPECT_EQ(PollBounded(registry, {fifo, served}), 1);
  EXPECT_THAT(registry.Get("a").status().message(),
              HasSubstr(fifo + ": not a regular file (weights must be a file)"));
  EXPECT_EQ(PollBounded(registry, {fifo, served}), 0);
  EXPECT_EQ(recorder.refused.size(), 1u) << "reported once, not every poll";

  // A FIFO renamed over the served file: refused, and the old weights keep serving.
  const std::string fifo2 = dir + "/next";
  ASSERT_EQ(mkfifo(fifo2.c_str(), 0600), 0);
  ASSERT_EQ(std::rename(fifo2.c_str(), served.c_str()), 0);
  EXPECT_EQ(PollBounded(registry, {fifo, served}), 0);
  absl::StatusOr<ModelStatus> b = registry.Status("b");
  ASSERT_TRUE(b.ok());
  EXPECT_THAT(b->last_error, HasSubstr("not a regular file"));
  EXPECT_EQ(b->current->model.version, Sha256Hex(good));
  // Watching goes on for every model.
  AtomicWrite(fifo, ModelBytes(Architecture::kCnnLstm, 2));
  EXPECT_EQ(PollBounded(registry, {fifo, served}), 1);
  EXPECT_TRUE(registry.Get("a").ok());
}

TEST(ModelRegistryTest, AFileOverTheSizeLimitIsRefusedUnreadNamingTheLimit) {
  const std::string dir = MakeTempDir("registry");
  const std::string path = dir + "/m.safetensors";
  const std::string good = ModelBytes(Architecture::kVanillaLstm, 1);
  ModelRegistry::Options options = NoSettle();
  options.max_file_bytes = static_cast<int64_t>(good.size());
  ModelRegistry registry(options, nullptr);
  ASSERT_TRUE(registry.Add("m", path).ok());
  AtomicWrite(path, good);
  EXPECT_EQ(registry.Poll(), 1);  // exactly at the limit
  AtomicWrite(path, good + " ");
  EXPECT_EQ(registry.Poll(), 0);
  absl::StatusOr<ModelStatus> status = registry.Status("m");
  ASSERT_TRUE(status.ok());
  EXPECT_THAT(status->last_error, HasSubstr(absl::StrCat(path, ": ", good.size() + 1,
                                                         " bytes is more than the limit of ",
                                                         good.size(), " (--max_weights_bytes)")));
  EXPECT_EQ(status->current->model.version, Sha256Hex(good));
}

TEST(ModelRegistryTest, AFreshlyWrittenFileWaitsToSettle) {
  const std::string dir = MakeTempDir("registry");
  const std::string path = dir + "/m.safetensors";
  ModelRegistry::Options options;
  options.settle = absl::Hours(1);
  ModelRegistry registry(options, nullptr);
  ASSERT_TRUE(registry.Add("m", path).ok());
  WriteFile(path, ModelBytes(Architecture::kCnnLstm, 1));
  EXPECT_EQ(registry.Poll(), 0);
  EXPECT_EQ(registry.Get("m").status().code(), absl::StatusCode::kUnavailable);
  EXPECT_EQ(registry.Poll(/*ignore_settle=*/true), 1);
}

TEST(ModelRegistryTest, ConfigMapSymlinkSwapIsFollowed) {
  const std::string dir = MakeTempDir("registry");
  namespace fs = std::filesystem;
  fs::create_directories(dir + "/v1");
  fs::create_directories(dir + "/v2");
  const std::string one = ModelBytes(Architecture::kCnnLstm, 1);
  const std::string two = ModelBytes(Architecture::kCnnLstm, 2);
  WriteFile(dir + "/v1/model.safetensors", one);
  WriteFile(dir + "/v2/model.safetensors", two);
  fs::create_directory_symlink("v1", dir + "/..data");
  fs::create_symlink("..data/model.safetensors", dir + "/model.safetensors");
  ModelRegistry registry(NoSettle(), nullptr);
  ASSERT_TRUE(registry.Add("m", dir + "/model.safetensors").ok());
  ASSERT_EQ(registry.Poll(), 1);
  EXPECT_EQ((*registry.Get("m"))->model.version, Sha256Hex(one));
  fs::create_directory_symlink("v2", dir + "/..data_tmp");
  fs::rename(dir + "/..data_tmp", dir + "/..data");
  ASSERT_EQ(registry.Poll(), 1);
  EXPECT_EQ((*registry.Get("m"))->model.version, Sha256Hex(two));
}

// Readers predict with whatever snapshot they get while a writer keeps replacing the file:
// every answer matches the version it came from.
TEST(ModelRegistryTest, ReadersRacingReloadsAlwaysSeeAConsistentModel) {
  const std::string dir = MakeTempDir("registry");
  const std::string path = dir + "/m.safetensors";
  constexpr int kVersions = 4;
  std::vector<std::string> bytes;
  std::map<std::string, std::vector<float>> expected;
  for (int v = 0; v < kVersions; ++v) {
    bytes.push_back(ModelBytes(Architecture::kCnnLstm, 10 + v));
    expected[Sha256Hex(bytes.back())] = CanaryFuture(*LoadModelFromBytes(bytes.back()));
  }
  AtomicWrite(path, bytes[0]);
  ModelRegistry registry(NoSettle(), nullptr);
  ASSERT_TRUE(registry.Add("m", path).ok());
  ASSERT_EQ(registry.Poll(), 1);
  std::atomic<bool> stop{false};
  std::atomic<int> bad{0}, calls{0};
  std::vector<std::thread> readers;
  for (int r = 0; r < 3; ++r) {
    readers.emplace_back([&] {
      const std::vector<float> canary = CanaryScene();
      std::vector<float> future(kFutureFloats);
      while (!stop.load()) {
        absl::StatusOr<std::shared_ptr<const ServedModel>> m = registry.Get("m");
        if (!m.ok() || !(*m)->model.predictor->Predict(canary, absl::MakeSpan(future)).ok() ||
            future != expected.at((*m)->model.version)) {
          bad++;
        }
        calls++;
      }
    });
  }
  for (int round = 1; round <= 12; ++round) {
    AtomicWrite(path, bytes[round % kVersions]);
    registry.Poll();
  }
  stop = true;
  for (std::thread& t : readers) t.join();
  EXPECT_EQ(bad.load(), 0);
  EXPECT_GT(calls.load(), 0);
  EXPECT_EQ((*registry.Get("m"))->model.version, Sha256Hex(bytes[12 % kVersions]));
}

}  // namespace
}  // namespace trajpred::server
