#include "model/weights/model_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <future>
#include <limits>
#include <map>
#include <string>

#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "model/weights/safetensors.h"
#include "model/weights/sha256.h"
#include "tests/model/test_util.h"
#include "util/file_io.h"

namespace trajpred {
namespace {

using ::testing::HasSubstr;

std::string CnnLstmBytes(const TensorMap& tensors, std::map<std::string, std::string> metadata = {
                                                       {"architecture", "cnn_lstm"}}) {
  return SerializeSafetensors({tensors, std::move(metadata)});
}

void ExpectRefused(const std::string& bytes, const std::string& message_part) {
  absl::StatusOr<LoadedModel> model = LoadModelFromBytes(bytes);
  ASSERT_FALSE(model.ok()) << "accepted a model that should fail with: " << message_part;
  EXPECT_EQ(model.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(model.status().message(), HasSubstr(message_part));
}

TEST(ModelFileTest, SaveAndLoadGiveTheSamePredictions) {
  const std::string path =
      ::testing::TempDir() + "/model_file_test_" + std::to_string(getpid()) + ".safetensors";
  for (Architecture arch : AllArchitectures()) {
    const ModelParams<float> params = InitParams(arch, 21);
    ASSERT_TRUE(SaveModelFile(path, params, {{"seed", "21"}}).ok());
    absl::StatusOr<LoadedModel> model = LoadModelFile(path);
    ASSERT_TRUE(model.ok()) << model.status();
    EXPECT_EQ(model->architecture, arch);
    EXPECT_EQ(model->metadata.at("seed"), "21");
    EXPECT_EQ(model->metadata.at("units"), "ft");
    EXPECT_EQ(model->version, Sha256Hex(*ReadFileBytes(path)));
    const std::vector<float> scenes = testing::RandomScenes(3, 1);
    std::vector<float> a(3 * kFutureFloats), b(3 * kFutureFloats);
    ASSERT_TRUE(MakePredictor(params)->Predict(scenes, absl::MakeSpan(a)).ok());
    ASSERT_TRUE(model->predictor->Predict(scenes, absl::MakeSpan(b)).ok());
    EXPECT_EQ(a, b) << ArchitectureName(arch);
  }
  std::filesystem::remove(path);
}

TEST(ModelFileTest, VersionChangesWithTheContents) {
  const std::string a = SerializeModel(InitParams(Architecture::kCnnLstm, 1), {});
  const std::string b = SerializeModel(InitParams(Architecture::kCnnLstm, 2), {});
  EXPECT_NE(LoadModelFromBytes(a)->version, LoadModelFromBytes(b)->version);
  EXPECT_EQ(LoadModelFromBytes(a)->version.size(), 64u);
}

TEST(ModelFileTest, RefusesMissingTensor) {
  TensorMap tensors = TensorsFromParams(InitParams(Architecture::kCnnLstm, 1));
  tensors.erase("conv2.weight");
  ExpectRefused(CnnLstmBytes(tensors), "tensor 'conv2.weight' is missing");
}

TEST(ModelFileTest, RefusesExtraTensor) {
  TensorMap tensors = TensorsFromParams(InitParams(Architecture::kCnnLstm, 1));
  tensors["fc_i.weight"] = Tensor{{128, 288}, std::vector<float>(128 * 288)};
  ExpectRefused(CnnLstmBytes(tensors), "tensor 'fc_i.weight' is not part of cnn_lstm");
}

TEST(ModelFileTest, RefusesMisshapenTensor) {
  TensorMap tensors = TensorsFromParams(InitParams(Architecture::kCnnLstm, 1));
  tensors["emb.weight"] = Tensor{{2, 16}, std::vector<float>(32)};
  ExpectRefused(CnnLstmBytes(tensors),
                "tensor 'emb.weight' has shape [2, 16], cnn_lstm needs [16, 2]");
}

TEST(ModelFileTest, RefusesNanAndInfValues) {
  TensorMap tensors = TensorsFromParams(InitParams(Architecture::kCnnLstm, 1));
  tensors["dec.weight_hh_l0"].data[17] = std::numeric_limits<float>::quiet_NaN();
  ExpectRefused(CnnLstmBytes(tensors), "tensor 'dec.weight_hh_l0' element 17 is not finite");
  tensors = TensorsFromParams(InitParams(Architecture::kCnnLstm, 1));
  tensors["out.bias"].data[1] = std::numeric_limits<float>::infinity();
  ExpectRefused(CnnLstmBytes(tensors), "tensor 'out.bias' element 1 is not finite");
}

TEST(ModelFileTest, RefusesWeightsWhoseCanaryPredictionOverflows) {
  // Decoder gates saturated open so that every hidden unit is tanh(≥1) > 0.76, then an output
  // layer of finite but huge weights: each value is finite, the prediction is +Inf.
  TensorMap tensors = TensorsFromParams(InitParams(Architecture::kCnnLstm, 1));
  for (const char* name : {"dec.weight_ih_l0", "dec.weight_hh_l0", "dec.bias_hh_l0"}) {
    for (float& w : tensors[name].data) w = 0.0f;
  }
  for (float& b : tensors["dec.bias_ih_l0"].data) b = 100.0f;
  for (float& w : tensors["out.weight"].data) w = 3e38f;
  ExpectRefused(CnnLstmBytes(tensors), "canary");
}

TEST(ModelFileTest, RefusesMissingOrUnknownArchitectureAndWrongUnits) {
  const TensorMap tensors = TensorsFromParams(InitParams(Architecture::kCnnLstm, 1));
  ExpectRefused(CnnLstmBytes(tensors, {}), "no 'architecture'");
  ExpectRefused(CnnLstmBytes(tensors, {{"architecture", "transformer"}}), "'transformer'");
  ExpectRefused(CnnLstmBytes(tensors, {{"architecture", "cnn_lstm"}, {"units", "m"}}),
                "units are 'm'");
  // The tensors of one architecture under the name of another.
  ExpectRefused(CnnLstmBytes(tensors, {{"architecture", "fc_lstm"}}), "fc_lstm");
}

TEST(ModelFileTest, SaysWhetherTheModelWasTrainedWithEmptySlots) {
  const ModelParams<float> params = InitParams(Architecture::kCnnLstm, 1);
  absl::StatusOr<LoadedModel> complete = LoadModelFromBytes(SerializeModel(params, {}));
  ASSERT_TRUE(complete.ok()) << complete.status();
  EXPECT_FALSE(TrainedWithEmptySlots(complete->metadata));
  absl::StatusOr<LoadedModel> trained =
      LoadModelFromBytes(SerializeModel(params, {{kEmptySlotsKey, kEmptySlotsTrained}}));
  ASSERT_TRUE(trained.ok()) << trained.status();
  EXPECT_TRUE(TrainedWithEmptySlots(trained->metadata));
  EXPECT_EQ(trained->metadata.at("empty_slots"), "trained");
  // The flag changes the file, not the weights' layout or what they predict.
  const std::vector<float> scenes = testing::RandomScenes(4, 2);
  const std::vector<SlotMask> masks = testing::RandomMasks(4, 3);
  std::vector<float> a(4 * kFutureFloats), b(4 * kFutureFloats);
  ASSERT_TRUE(complete->predictor->Predict(scenes, masks, absl::MakeSpan(a)).ok());
  ASSERT_TRUE(trained->predictor->Predict(scenes, masks, absl::MakeSpan(b)).ok());
  EXPECT_EQ(a, b);
  ExpectRefused(SerializeModel(params, {{kEmptySlotsKey, "yes"}}),
                "empty_slots is 'yes', expected 'trained' or no entry");
}

// The output base is not a tensor: the file's metadata carries it, written from the parameters.
TEST(ModelFileTest, TheOutputBaseRoundTripsThroughTheMetadata) {
  ModelParams<float> params = InitParams(Architecture::kCnnLstm, 1);
  absl::StatusOr<ModelParamsFile> origin = [&] {
    const std::string path = ::testing::TempDir() + "/base_" + std::to_string(getpid());
    EXPECT_TRUE(SaveModelFile(path, params, {{kOutputBaseKey, "constant_velocity"}}).ok());
    return LoadModelParamsFile(path);
  }();
  ASSERT_TRUE(origin.ok()) << origin.status();
  // The parameters decide: a stale key in the metadata given is not written.
  EXPECT_EQ(origin->params.base, OutputBase::kOrigin);
  EXPECT_FALSE(origin->metadata.count(kOutputBaseKey));
  params.base = OutputBase::kConstantVelocity;
  absl::StatusOr<LoadedModel> based = LoadModelFromBytes(SerializeModel(params, {}));
  ASSERT_TRUE(based.ok()) << based.status();
  EXPECT_EQ(based->metadata.at(kOutputBaseKey), "constant_velocity");
  const std::vector<float> scenes = testing::RandomScenes(2, 3);
  std::vector<float> a(2 * kFutureFloats), b(2 * kFutureFloats);
  ASSERT_TRUE(MakePredictor(params)->Predict(scenes, absl::MakeSpan(a)).ok());
  ASSERT_TRUE(based->predictor->Predict(scenes, absl::MakeSpan(b)).ok());
  EXPECT_EQ(a, b);
  TensorMap tensors = TensorsFromParams(params);
  ExpectRefused(CnnLstmBytes(tensors, {{"architecture", "cnn_lstm"}, {kOutputBaseKey, "cv"}}),
                "output_base: output base 'cv' is neither origin nor constant_velocity");
}

TEST(ModelFileTest, RefusesMetadataTooLargeForAReply) {
  const TensorMap tensors = TensorsFromParams(InitParams(Architecture::kCnnLstm, 1));
  std::map<std::string, std::string> metadata = {{"architecture", "cnn_lstm"}};
  metadata["notes"] = std::string(kMaxModelMetadataBytes - 12 - 5 - 8, 'x');  // exactly at it
  ASSERT_TRUE(LoadModelFromBytes(CnnLstmBytes(tensors, metadata)).ok());
  metadata["notes"] += "x";
  ExpectRefused(CnnLstmBytes(tensors, metadata),
                "__metadata__ holds 65537 bytes, more than the limit of 65536");
}

TEST(ModelFileTest, TheOwningLoadGivesTheSameModel) {
  const std::string bytes = SerializeModel(InitParams(Architecture::kFcLstm, 2), {});
  absl::StatusOr<LoadedModel> viewed = LoadModelFromBytes(absl::string_view(bytes));
  absl::StatusOr<LoadedModel> owned = LoadModelFromBytes(std::string(bytes));
  ASSERT_TRUE(viewed.ok() && owned.ok());
  EXPECT_EQ(owned->version, viewed->version);
  EXPECT_EQ(owned->version, Sha256Hex(bytes));
  EXPECT_EQ(owned->metadata, viewed->metadata);
}

TEST(ModelFileTest, AFifoIsRefusedWithoutWaitingForAWriter) {
  const std::string path = ::testing::TempDir() + "/fifo_" + std::to_string(getpid());
  ASSERT_EQ(mkfifo(path.c_str(), 0600), 0);
  // Without a writer, a blocking open would never return: the load runs aside, bounded.
  std::future<absl::StatusOr<LoadedModel>> load =
      std::async(std::launch::async, [&] { return LoadModelFile(path); });
  if (load.wait_for(std::chrono::seconds(10)) != std::future_status::ready) {
    ADD_FAILURE() << "loading a FIFO blocked";
    const int unblock = open(path.c_str(), O_WRONLY | O_NONBLOCK);
    if (unblock >= 0) close(unblock);
  }
  absl::StatusOr<LoadedModel> model = load.get();
  EXPECT_EQ(model.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(model.status().message(), HasSubstr("'" + path + "' is not a regular file"));
  std::filesystem::remove(path);
}

TEST(ModelFileTest, AFileOverTheReadLimitIsRefusedNamingIt) {
  const std::string path =
      ::testing::TempDir() + "/limit_" + std::to_string(getpid()) + ".safetensors";
  ASSERT_TRUE(WriteFileAtomically(path, std::string(1000, 'a')).ok());
  absl::StatusOr<std::string> over = ReadFileBytes(path, 999);
  EXPECT_EQ(over.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_THAT(over.status().message(),
              HasSubstr("is 1000 bytes, more than the limit of 999 bytes"));
  absl::StatusOr<std::string> at = ReadFileBytes(path, 1000);
  ASSERT_TRUE(at.ok());
  EXPECT_EQ(at->size(), 1000u);
  std::filesystem::remove(path);
}

// The trajpred commands read weights files without a bound (the server had its own).
TEST(ModelFileTest, LoadModelFileRefusesAFileOverItsBoundUnread) {
  const std::string path =
      ::testing::TempDir() + "/huge_" + std::to_string(getpid()) + ".safetensors";
  ASSERT_TRUE(WriteFileAtomically(path, "").ok());
  ASSERT_EQ(truncate(path.c_str(), kMaxModelFileBytes + 1), 0);  // sparse: no disk, no reading
  absl::StatusOr<LoadedModel> model = LoadModelFile(path);
  EXPECT_EQ(model.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_THAT(model.status().message(),
              HasSubstr(absl::StrCat("the limit of ", kMaxModelFileBytes, " bytes")));
  std::filesystem::remove(path);
}

TEST(ModelFileTest, MissingFileIsNotFoundAndNamesThePath) {
  absl::StatusOr<LoadedModel> model = LoadModelFile("/nonexistent/dir/m.safetensors");
  EXPECT_EQ(model.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(model.status().message(), HasSubstr("/nonexistent/dir/m.safetensors"));
}

TEST(ModelFileTest, ErrorsArePrefixedWithThePath) {
  const std::string path =
      ::testing::TempDir() + "/truncated_" + std::to_string(getpid()) + ".safetensors";
  const std::string bytes = SerializeModel(InitParams(Architecture::kFcLstm, 1), {});
  ASSERT_TRUE(WriteFileAtomically(path, bytes.substr(0, bytes.size() / 2)).ok());
  absl::StatusOr<LoadedModel> model = LoadModelFile(path);
  EXPECT_EQ(model.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(model.status().message(), HasSubstr(path + ": safetensors:"));
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace trajpred
