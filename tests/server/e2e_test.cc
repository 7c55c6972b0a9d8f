// End to end: the real trajpred-server on a loopback port, called through the generated stubs.
// Answers must equal the in-process model after the wire conversion; every bad input gets its
// status code and a message naming the field.
#include <signal.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <thread>
#include <utility>

#include "absl/strings/str_cat.h"
#include "client/generated_scenes.h"
#include "gmock/gmock.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "gtest/gtest.h"
#include "model/core/scene_layout.h"
#include "model/kernels/isa.h"
#include "model/weights/model_file.h"
#include "model/weights/sha256.h"
#include "proto/codec/scene_codec.h"
#include "tests/server/batch_load.h"
#include "tests/server/server_process.h"
#include "util/file_io.h"

namespace trajpred::testing {
namespace {

namespace v1 = trajpred::v1;
using ::testing::HasSubstr;

// What the in-process model answers for a wire scene, through the server's own conversion.
v1::Trajectory Expected(const LoadedModel& model, const v1::Scene& scene) {
  std::vector<float> in(kSceneFloats), out(kFutureFloats);
  api::EgoOrigin origin;
  EXPECT_FALSE(api::EncodeScene(scene, "scene", in.data(), &origin).has_value());
  EXPECT_TRUE(model.predictor->Predict(in, absl::MakeSpan(out)).ok());
  v1::Trajectory t;
  api::DecodeFuture(out.data(), origin, &t);
  return t;
}

void ExpectSameTrajectory(const v1::Trajectory& got, const v1::Trajectory& want) {
  ASSERT_EQ(got.points_size(), kFuturePoints);
  ASSERT_EQ(want.points_size(), kFuturePoints);
  for (int i = 0; i < kFuturePoints; ++i) {
    // Batched and single forward passes may round differently in the last float bits.
    EXPECT_NEAR(got.points(i).x(), want.points(i).x(), 1e-4 + 1e-6 * std::fabs(want.points(i).x()));
    EXPECT_NEAR(got.points(i).y(), want.points(i).y(), 1e-4 + 1e-6 * std::fabs(want.points(i).y()));
  }
}

class E2eTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = MakeTempDir("e2e");
    cnn_bytes_ = ModelBytes(Architecture::kCnnLstm, 11);
    fc_bytes_ = ModelBytes(Architecture::kFcLstm, 12);
    WriteFile(dir_ + "/cnn.safetensors", cnn_bytes_);
    WriteFile(dir_ + "/fc.safetensors", fc_bytes_);
    cnn_ = *LoadModelFromBytes(cnn_bytes_);
    fc_ = *LoadModelFromBytes(fc_bytes_);
  }
  std::vector<std::string> ModelArgs() const {
    return {"--model=cnn=" + dir_ + "/cnn.safetensors,fc=" + dir_ + "/fc.safetensors",
            "--max_batch_scenes", "300"};
  }

  std::string dir_;
  std::string cnn_bytes_, fc_bytes_;
  LoadedModel cnn_, fc_;
};

TEST_F(E2eTest, PredictEqualsTheInProcessModelInTheCallersFrame) {
  ServerProcess server(ModelArgs());
  auto stub = server.Stub();
  std::mt19937_64 rng(5);
  for (int i = 0; i < 20; ++i) {
    // Far from the frame's origin, so that the ego-centring is exercised.
    const v1::Scene scene = client::GenerateScene(rng, 1234.5 + i, 98765.4 + 50 * i);
    for (const char* name : {"", "cnn", "fc"}) {
      v1::PredictRequest request;
      request.set_model(name);
      *request.mutable_scene() = scene;
      v1::PredictResponse response;
      grpc::ClientContext ctx;
      ASSERT_TRUE(stub->Predict(&ctx, request, &response).ok());
      const bool is_fc = std::string(name) == "fc";
      const LoadedModel& model = is_fc ? fc_ : cnn_;
      EXPECT_EQ(response.model().name(), is_fc ? "fc" : "cnn");
      EXPECT_EQ(response.model().version(), Sha256Hex(is_fc ? fc_bytes_ : cnn_bytes_));
      EXPECT_EQ(response.model().architecture(), is_fc ? "fc_lstm" : "cnn_lstm");
      ExpectSameTrajectory(response.trajectory(), Expected(model, scene));
    }
  }
}

// --model_precision=cnn=bf16 serves cnn through the bf16 kernel, as LoadModelFromBytes in bf16
// answers and not as fp32 does, while fc stays fp32; model info says which. The shipped cnn_lstm
// (random weights answer within a few feet of the ego, where bf16 and fp32 differ too little
// to tell apart).
TEST_F(E2eTest, ServesAModelInBf16WhenAsked) {
  if (!PrecisionSupported(Precision::kBf16)) {
    GTEST_SKIP() << "this CPU lacks AVX512_BF16: the server refuses bf16 here (server_cli_test)";
  }
  absl::StatusOr<std::string> shipped =
      ReadFileBytes(TRAJPRED_SOURCE_DIR "/models/cnn_lstm_us101.safetensors");
  ASSERT_TRUE(shipped.ok()) << shipped.status();
  WriteFile(dir_ + "/cnn.safetensors", *shipped);
  const LoadedModel cnn_fp32 = *LoadModelFromBytes(*shipped);
  const LoadedModel cnn_bf16 = *LoadModelFromBytes(*shipped, Precision::kBf16);
  std::vector<std::string> args = ModelArgs();
  args.push_back("--model_precision=cnn=bf16");
  ServerProcess server(args);
  auto stub = server.Stub();
  std::mt19937_64 rng(7);
  double largest_from_fp32 = 0;
  for (int i = 0; i < 10; ++i) {
    const v1::Scene scene = client::GenerateScene(rng, 1234.5 + i, 98765.4 + 50 * i);
    for (const char* name : {"cnn", "fc"}) {
      v1::PredictRequest request;
      request.set_model(name);
      *request.mutable_scene() = scene;
      v1::PredictResponse response;
      grpc::ClientContext ctx;
      ASSERT_TRUE(stub->Predict(&ctx, request, &response).ok());
      if (std::string(name) == "fc") {
        ExpectSameTrajectory(response.trajectory(), Expected(fc_, scene));
        continue;
      }
      ExpectSameTrajectory(response.trajectory(), Expected(cnn_bf16, scene));
      const v1::Trajectory fp32 = Expected(cnn_fp32, scene);
      for (int p = 0; p < kFuturePoints; ++p) {
        largest_from_fp32 = std::max(
            {largest_from_fp32, std::fabs(response.trajectory().points(p).x() - fp32.points(p).x()),
             std::fabs(response.trajectory().points(p).y() - fp32.points(p).y())});
      }
    }
  }
  // Far more than ExpectSameTrajectory's rounding allowance: these answers are not fp32's.
  EXPECT_GT(largest_from_fp32, 1e-3);
  for (const auto& [name, precision] : {std::pair{"cnn", "bf16"}, std::pair{"fc", "fp32"}}) {
    v1::GetModelInfoRequest request;
    request.set_model(name);
    v1::GetModelInfoResponse info;
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub->GetModelInfo(&ctx, request, &info).ok());
    EXPECT_EQ(info.info().precision(), precision) << name;
  }
  EXPECT_THAT(server.Log(), HasSubstr("precision=bf16"));
}

TEST_F(E2eTest, BatchPredictAnswersEverySceneAndNamesTheBadOne) {
  ServerProcess server(ModelArgs());
  auto stub = server.Stub();
  std::mt19937_64 rng(6);
  v1::BatchPredictRequest request;
  for (int i = 0; i < 257; ++i) *request.add_scenes() = client::GenerateScene(rng, 3.0, 500.0 + i);
  request.mutable_scenes(100)->mutable_tracks(2)->mutable_points(7)->set_y(
      std::numeric_limits<double>::quiet_NaN());
  v1::BatchPredictResponse response;
  grpc::ClientContext ctx;
  ASSERT_TRUE(stub->BatchPredict(&ctx, request, &response).ok());
  EXPECT_EQ(response.model().name(), "cnn");
  ASSERT_EQ(response.results_size(), 257);
  for (int i = 0; i < 257; ++i) {
    if (i == 100) {
      ASSERT_TRUE(response.results(i).has_error());
      EXPECT_EQ(response.results(i).error().code(), 3);
      EXPECT_EQ(response.results(i).error().slot(), 3);
      EXPECT_EQ(response.results(i).error().point(), 7);
      EXPECT_THAT(response.results(i).error().message(),
                  HasSubstr("scenes[100] slot 3 (left-lane preceding) point 7: y is NaN"));
      continue;
    }
    ASSERT_TRUE(response.results(i).has_trajectory()) << i;
    ExpectSameTrajectory(response.results(i).trajectory(), Expected(cnn_, request.scenes(i)));
  }
}

struct BadInput {
  const char* what;
  std::function<void(v1::Scene&)> spoil;
  const char* message;
};

// Bad values in a well-formed scene, which the typed and the packed form name alike.
std::vector<BadInput> BadPointCases() {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  return {
      {"NaN", [nan](v1::Scene& s) { s.mutable_tracks(8)->mutable_points(3)->set_x(nan); },
       "slot 9 (right-lane preceding) point 3: x is NaN"},
      {"Inf", [inf](v1::Scene& s) { s.mutable_tracks(0)->mutable_points(0)->set_y(-inf); },
       "slot 1 (left-lane following) point 0: y is infinite"},
      {"ego NaN now", [nan](v1::Scene& s) { s.mutable_tracks(4)->mutable_points(15)->set_x(nan); },
       "slot 5 (ego) point 15: x is NaN"},
      {"absurd magnitude",
       [](v1::Scene& s) { s.mutable_tracks(5)->mutable_points(9)->set_y(3e12); },
       "slot 6 (own-lane preceding) point 9: y = 3e+12 m is beyond"},
      {"far from the ego",
       [](v1::Scene& s) { s.mutable_tracks(1)->mutable_points(15)->set_x(5000.0); },
       "slot 2 (left-lane nearest) point 15: x = 5000 m is"},
  };
}

TEST_F(E2eTest, EveryBadInputIsInvalidArgumentNamingTheField) {
  ServerProcess server(ModelArgs());
  auto stub = server.Stub();
  std::mt19937_64 rng(7);
  const v1::Scene good = client::GenerateScene(rng);
  std::vector<BadInput> cases = {
      {"no tracks", [](v1::Scene& s) { s.clear_tracks(); }, "scene has 0 tracks, expected 9"},
      {"ten tracks", [](v1::Scene& s) { *s.add_tracks() = s.tracks(0); }, "has 10 tracks"},
      {"short track", [](v1::Scene& s) { s.mutable_tracks(6)->mutable_points()->RemoveLast(); },
       "slot 7 (right-lane following) has 15 points, expected 16"},
  };
  for (BadInput& c : BadPointCases()) cases.push_back(std::move(c));
  for (const BadInput& c : cases) {
    v1::PredictRequest request;
    *request.mutable_scene() = good;
    c.spoil(*request.mutable_scene());
    v1::PredictResponse response;
    grpc::ClientContext ctx;
    grpc::Status status = stub->Predict(&ctx, request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << c.what;
    EXPECT_THAT(status.error_message(), HasSubstr(c.message)) << c.what;
  }
  {
    v1::PredictRequest request;
    request.set_model("nope");
    *request.mutable_scene() = good;
    v1::PredictResponse response;
    grpc::ClientContext ctx;
    grpc::Status status = stub->Predict(&ctx, request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::NOT_FOUND);
    EXPECT_THAT(status.error_message(), HasSubstr("no model named 'nope' (serving: cnn, fc)"));
  }
  {
    v1::BatchPredictRequest request;
    for (int i = 0; i < 301; ++i) *request.add_scenes() = good;
    v1::BatchPredictResponse response;
    grpc::ClientContext ctx;
    grpc::Status status = stub->BatchPredict(&ctx, request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_THAT(status.error_message(),
                HasSubstr("301 scenes is more than this server's limit of 300"));
  }
  {
    v1::PredictRequest request;
    *request.mutable_scene() = good;
    v1::PredictResponse response;
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() - std::chrono::seconds(1));
    EXPECT_EQ(stub->Predict(&ctx, request, &response).error_code(),
              grpc::StatusCode::DEADLINE_EXCEEDED);
  }
  // The server is unchanged by all of this: a good call still gets the right answer.
  v1::PredictRequest request;
  *request.mutable_scene() = good;
  v1::PredictResponse response;
  grpc::ClientContext ctx;
  ASSERT_TRUE(stub->Predict(&ctx, request, &response).ok());
  ExpectSameTrajectory(response.trajectory(), Expected(cnn_, good));
}

v1::PackedScenes PackScenes(const std::vector<v1::Scene>& scenes) {
  v1::PackedScenes packed;
  packed.set_count(static_cast<int>(scenes.size()));
  for (const v1::Scene& scene : scenes) {
    EXPECT_TRUE(api::AppendPackedScene(scene, packed.mutable_xy()).ok());
  }
  return packed;
}

std::string Bits(const v1::Trajectory& t) { return t.SerializeAsString(); }

v1::Trajectory PackedFuture(const v1::PackedTrajectories& packed, int i) {
  v1::Trajectory t;
  EXPECT_EQ(packed.xy().size(), static_cast<size_t>(packed.count()) * api::kPackedFutureBytes);
  api::UnpackFuture(packed.xy().data() + i * api::kPackedFutureBytes, &t);
  return t;
}

TEST_F(E2eTest, PackedAndTypedFormsGiveTheSameAnswersToTheLastBit) {
  ServerProcess server(ModelArgs());
  auto stub = server.Stub();
  std::mt19937_64 rng(8);
  // Absolute coordinates of ~10^6 m, as UTM callers send them.
  std::vector<v1::Scene> scenes;
  for (int i = 0; i < 257; ++i) {
    scenes.push_back(client::GenerateScene(rng, 512345.6 + i, 5.4e6 + 40.0 * i));
  }
  for (int i = 0; i < 10; ++i) {
    v1::PredictRequest typed;
    *typed.mutable_scene() = scenes[i];
    v1::PredictResponse want;
    grpc::ClientContext typed_ctx;
    ASSERT_TRUE(stub->Predict(&typed_ctx, typed, &want).ok());
    for (const bool packed_response : {false, true}) {
      for (const bool packed_request : {false, true}) {
        v1::PredictRequest request;
        if (packed_request) {
          *request.mutable_packed_scene() = PackScenes({scenes[i]});
        } else {
          *request.mutable_scene() = scenes[i];
        }
        request.set_packed_response(packed_response);
        v1::PredictResponse got;
        grpc::ClientContext ctx;
        ASSERT_TRUE(stub->Predict(&ctx, request, &got).ok());
        EXPECT_EQ(got.model().version(), want.model().version());
        if (packed_response) {
          EXPECT_FALSE(got.has_trajectory());
          ASSERT_EQ(got.packed_trajectory().count(), 1);
          EXPECT_EQ(Bits(PackedFuture(got.packed_trajectory(), 0)), Bits(want.trajectory()));
        } else {
          EXPECT_EQ(Bits(got.trajectory()), Bits(want.trajectory()));
        }
      }
    }
  }
  v1::BatchPredictRequest typed;
  for (const v1::Scene& scene : scenes) *typed.add_scenes() = scene;
  v1::BatchPredictResponse want;
  grpc::ClientContext typed_ctx;
  ASSERT_TRUE(stub->BatchPredict(&typed_ctx, typed, &want).ok());
  v1::BatchPredictRequest packed;
  *packed.mutable_packed_scenes() = PackScenes(scenes);
  for (const bool packed_response : {false, true}) {
    packed.set_packed_response(packed_response);
    v1::BatchPredictResponse got;
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub->BatchPredict(&ctx, packed, &got).ok());
    if (packed_response) {
      EXPECT_EQ(got.results_size(), 0);
      EXPECT_EQ(got.packed_errors_size(), 0);
      ASSERT_EQ(got.packed_trajectories().count(), 257);
    } else {
      ASSERT_EQ(got.results_size(), 257);
    }
    for (int i = 0; i < 257; ++i) {
      const v1::Trajectory answer = packed_response ? PackedFuture(got.packed_trajectories(), i)
                                                    : got.results(i).trajectory();
      EXPECT_EQ(Bits(answer), Bits(want.results(i).trajectory())) << i;
    }
  }
}

// A track without points is an empty slot. A model that reads the ego alone answers as if the
// neighbours were there, one trained with empty slots answers the masked scene (exactly as the
// in-process model does, typed and packed), one trained on complete scenes refuses it
// FAILED_PRECONDITION naming the slot; an empty ego, or a packed mask without it, is
// INVALID_ARGUMENT naming slot 5 whatever the model.
TEST_F(E2eTest, EmptySlotsAreAnsweredByTheModelsThatReadThemAndRefusedByTheOthers) {
  const std::string vanilla_bytes = ModelBytes(Architecture::kVanillaLstm, 13);
  const std::string trained_bytes = SerializeModel(InitParams(Architecture::kCnnLstm, 14),
                                                   {{kEmptySlotsKey, kEmptySlotsTrained}});
  WriteFile(dir_ + "/vanilla.safetensors", vanilla_bytes);
  WriteFile(dir_ + "/trained.safetensors", trained_bytes);
  const LoadedModel vanilla = *LoadModelFromBytes(vanilla_bytes);
  const LoadedModel trained = *LoadModelFromBytes(trained_bytes);
  ServerProcess server({"--model=cnn=" + dir_ + "/cnn.safetensors,vanilla=" + dir_ +
                        "/vanilla.safetensors,trained=" + dir_ + "/trained.safetensors"});
  auto stub = server.Stub();
  std::mt19937_64 rng(9);
  v1::Scene full = client::GenerateScene(rng, 250.0, 1800.0);
  v1::Scene alone_left = full;  // the ego by the median: no left lane
  for (int s = 0; s < 3; ++s) alone_left.mutable_tracks(s)->clear_points();
  v1::Scene no_ego = full;
  no_ego.mutable_tracks(kEgoSlot)->clear_points();

  auto predict = [&](const char* model, const v1::Scene& scene, v1::PredictResponse* response) {
    v1::PredictRequest request;
    request.set_model(model);
    *request.mutable_scene() = scene;
    grpc::ClientContext ctx;
    return stub->Predict(&ctx, request, response);
  };
  v1::PredictResponse response;
  ASSERT_TRUE(predict("vanilla", alone_left, &response).ok());
  ExpectSameTrajectory(response.trajectory(), Expected(vanilla, full));

  ASSERT_TRUE(predict("trained", alone_left, &response).ok());
  std::vector<float> in(kSceneFloats), out(kFutureFloats);
  api::EgoOrigin origin;
  SlotMask mask = 0;
  ASSERT_FALSE(api::EncodeScene(alone_left, "scene", in.data(), &origin, &mask).has_value());
  EXPECT_EQ(mask, 0x1F8);
  const std::vector<SlotMask> masks = {mask};
  ASSERT_TRUE(trained.predictor->Predict(in, masks, absl::MakeSpan(out)).ok());
  v1::Trajectory want;
  api::DecodeFuture(out.data(), origin, &want);
  ExpectSameTrajectory(response.trajectory(), want);
  EXPECT_NE(Bits(response.trajectory()), Bits(Expected(trained, full)));

  grpc::Status s = predict("cnn", alone_left, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_THAT(s.error_message(),
              HasSubstr("scene slot 1 (left-lane following) is empty, and model 'cnn' (cnn_lstm) "
                        "was trained on complete scenes only"));
  for (const char* model : {"cnn", "vanilla", "trained"}) {
    s = predict(model, no_ego, &response);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << model;
    EXPECT_THAT(s.error_message(),
                HasSubstr("scene slot 5 (ego) has no points: the ego slot is never empty"));
  }

  // A batch names each scene's problem; the packed form with slot_masks answers alike.
  v1::BatchPredictRequest batch;
  batch.set_model("cnn");
  for (const v1::Scene* scene : {&full, &alone_left, &no_ego}) *batch.add_scenes() = *scene;
  v1::BatchPredictResponse got;
  {
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub->BatchPredict(&ctx, batch, &got).ok());
  }
  ASSERT_EQ(got.results_size(), 3);
  EXPECT_TRUE(got.results(0).has_trajectory());
  EXPECT_EQ(got.results(1).error().code(), static_cast<int>(grpc::StatusCode::FAILED_PRECONDITION));
  EXPECT_EQ(got.results(1).error().slot(), 1);
  EXPECT_EQ(got.results(2).error().code(), static_cast<int>(grpc::StatusCode::INVALID_ARGUMENT));
  EXPECT_EQ(got.results(2).error().slot(), 5);

  batch.set_model("trained");
  batch.mutable_scenes()->RemoveLast();
  v1::BatchPredictResponse typed;
  {
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub->BatchPredict(&ctx, batch, &typed).ok());
  }
  v1::BatchPredictRequest packed;
  packed.set_model("trained");
  packed.mutable_packed_scenes()->set_count(2);
  for (const v1::Scene* scene : {&full, &alone_left}) {
    ASSERT_TRUE(api::AppendPackedScene(*scene, packed.mutable_packed_scenes()->mutable_xy(),
                                       packed.mutable_packed_scenes()->mutable_slot_masks())
                    .ok());
  }
  {
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub->BatchPredict(&ctx, packed, &got).ok());
  }
  ASSERT_EQ(got.results_size(), 2);
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(Bits(got.results(i).trajectory()), Bits(typed.results(i).trajectory())) << i;
  }
  // The mask without the ego, bits beyond slot 9, and a mask array of the wrong length.
  std::string* masks_bytes = packed.mutable_packed_scenes()->mutable_slot_masks();
  (*masks_bytes)[4] = static_cast<char>(0xEF);  // scene 1: 0x1EF, every slot but the ego's
  (*masks_bytes)[5] = 0x01;
  {
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub->BatchPredict(&ctx, packed, &got).ok());
  }
  EXPECT_EQ(got.results(1).error().slot(), 5);
  EXPECT_THAT(got.results(1).error().message(),
              HasSubstr("scenes[1] slot 5 (ego) is empty in slot mask 0x1ef"));
  (*masks_bytes)[5] = 0x05;  // 0x5EF
  {
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub->BatchPredict(&ctx, packed, &got).ok());
  }
  EXPECT_THAT(got.results(1).error().message(),
              HasSubstr("scenes[1] slot mask 0x5ef has bits beyond slot 9"));
  masks_bytes->resize(5);
  grpc::ClientContext ctx;
  s = stub->BatchPredict(&ctx, packed, &got);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), HasSubstr("packed_scenes: slot_masks has 5 bytes, but count 2"));
}

// The packed twin of every bad input of the typed form: the same code, the same message naming
// the scene, slot and point; and the packed form's own mistakes named.
TEST_F(E2eTest, EveryBadPackedInputIsInvalidArgumentNamingTheField) {
  ServerProcess server(ModelArgs());
  auto stub = server.Stub();
  std::mt19937_64 rng(7);
  const v1::Scene good = client::GenerateScene(rng);
  const std::vector<BadInput> cases = BadPointCases();
  for (const BadInput& c : cases) {
    v1::Scene bad = good;
    c.spoil(bad);
    v1::PredictRequest typed;
    *typed.mutable_scene() = bad;
    v1::PredictResponse response;
    grpc::ClientContext typed_ctx;
    const grpc::Status want = stub->Predict(&typed_ctx, typed, &response);
    v1::PredictRequest request;
    *request.mutable_packed_scene() = PackScenes({bad});
    grpc::ClientContext ctx;
    const grpc::Status status = stub->Predict(&ctx, request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << c.what;
    EXPECT_EQ(status.error_code(), want.error_code()) << c.what;
    EXPECT_EQ(status.error_message(), want.error_message()) << c.what;
    EXPECT_THAT(status.error_message(), HasSubstr(absl::StrCat("scene ", c.message))) << c.what;

    // In a batch, with the packed response's errors naming the scene by index too.
    v1::BatchPredictRequest batch;
    *batch.mutable_packed_scenes() = PackScenes({good, good, bad, good});
    batch.set_packed_response(true);
    v1::BatchPredictResponse batch_response;
    grpc::ClientContext batch_ctx;
    ASSERT_TRUE(stub->BatchPredict(&batch_ctx, batch, &batch_response).ok()) << c.what;
    ASSERT_EQ(batch_response.packed_errors_size(), 1) << c.what;
    const v1::SceneError error = batch_response.packed_errors(0);
    EXPECT_EQ(error.code(), 3) << c.what;
    EXPECT_EQ(error.scene(), 2) << c.what;
    EXPECT_THAT(error.message(), HasSubstr(absl::StrCat("scenes[2] ", c.message))) << c.what;
    const v1::Trajectory refused = PackedFuture(batch_response.packed_trajectories(), 2);
    for (const v1::Point& p : refused.points()) EXPECT_TRUE(std::isnan(p.x()) && std::isnan(p.y()));
    EXPECT_EQ(Bits(PackedFuture(batch_response.packed_trajectories(), 3)),
              Bits(PackedFuture(batch_response.packed_trajectories(), 0)));
    // The typed response to packed scenes reads as it does for typed scenes.
    batch.set_packed_response(false);
    grpc::ClientContext typed_batch_ctx;
    ASSERT_TRUE(stub->BatchPredict(&typed_batch_ctx, batch, &batch_response).ok()) << c.what;
    ASSERT_TRUE(batch_response.results(2).has_error()) << c.what;
    EXPECT_EQ(batch_response.results(2).error().slot(), error.slot()) << c.what;
    EXPECT_EQ(batch_response.results(2).error().point(), error.point()) << c.what;
    EXPECT_EQ(batch_response.results(2).error().message(), error.message()) << c.what;
  }

  struct Malformed {
    const char* what;
    std::function<void(v1::PredictRequest&)> spoil;
    const char* message;
  };
  const std::vector<Malformed> malformed = {
      {"short xy",
       [](v1::PredictRequest& r) { r.mutable_packed_scene()->mutable_xy()->pop_back(); },
       "packed_scene: xy has 2303 bytes, but count 1 needs 2304"},
      {"two scenes", [](v1::PredictRequest& r) { r.mutable_packed_scene()->set_count(2); },
       "packed_scene: count is 2, expected 1"},
      {"both forms", [&good](v1::PredictRequest& r) { *r.mutable_scene() = good; },
       "set scene or packed_scene, not both"},
  };
  for (const Malformed& c : malformed) {
    v1::PredictRequest request;
    *request.mutable_packed_scene() = PackScenes({good});
    c.spoil(request);
    v1::PredictResponse response;
    grpc::ClientContext ctx;
    const grpc::Status status = stub->Predict(&ctx, request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << c.what;
    EXPECT_THAT(status.error_message(), HasSubstr(c.message)) << c.what;
  }
  const std::vector<std::pair<std::function<void(v1::BatchPredictRequest&)>, const char*>>
      malformed_batches = {
          {[](v1::BatchPredictRequest& r) { r.mutable_packed_scenes()->set_count(4); },
           "packed_scenes: xy has 6912 bytes, but count 4 needs 9216"},
          {[](v1::BatchPredictRequest& r) { r.mutable_packed_scenes()->set_count(-3); },
           "packed_scenes: count is -3, negative"},
          {[&good](v1::BatchPredictRequest& r) { *r.add_scenes() = good; },
           "set scenes or packed_scenes, not both"},
          {[&good](v1::BatchPredictRequest& r) {
             *r.mutable_packed_scenes() = PackScenes(std::vector<v1::Scene>(301, good));
           },
           "301 scenes is more than this server's limit of 300"},
      };
  for (const auto& [spoil, message] : malformed_batches) {
    v1::BatchPredictRequest request;
    *request.mutable_packed_scenes() = PackScenes({good, good, good});
    spoil(request);
    v1::BatchPredictResponse response;
    grpc::ClientContext ctx;
    const grpc::Status status = stub->BatchPredict(&ctx, request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << message;
    EXPECT_THAT(status.error_message(), HasSubstr(message));
  }
  // The server is unchanged by all of this.
  v1::PredictRequest request;
  *request.mutable_packed_scene() = PackScenes({good});
  v1::PredictResponse response;
  grpc::ClientContext ctx;
  ASSERT_TRUE(stub->Predict(&ctx, request, &response).ok());
  ExpectSameTrajectory(response.trajectory(), Expected(cnn_, good));
}

// Co-located clients over a Unix domain socket in a temporary directory: both wire forms.
TEST_F(E2eTest, ServesOverAUnixDomainSocket) {
  const std::string path = dir_ + "/trajpred.sock";
  std::vector<std::string> args = ModelArgs();
  args.insert(args.end(), {"--address", "unix:" + path});
  ServerProcess server(args);
  auto stub = v1::TrajectoryPredictor::NewStub(
      grpc::CreateChannel("unix:" + path, grpc::InsecureChannelCredentials()));
  std::mt19937_64 rng(9);
  const v1::Scene scene = client::GenerateScene(rng, 4.2e5, 4.1e6);
  v1::PredictRequest request;
  *request.mutable_scene() = scene;
  v1::PredictResponse typed;
  grpc::ClientContext ctx;
  ASSERT_TRUE(stub->Predict(&ctx, request, &typed).ok());
  ExpectSameTrajectory(typed.trajectory(), Expected(cnn_, scene));
  request.clear_scene();
  *request.mutable_packed_scene() = PackScenes({scene});
  request.set_packed_response(true);
  v1::PredictResponse packed;
  grpc::ClientContext packed_ctx;
  ASSERT_TRUE(stub->Predict(&packed_ctx, request, &packed).ok());
  EXPECT_EQ(Bits(PackedFuture(packed.packed_trajectory(), 0)), Bits(typed.trajectory()));
  server.Signal(SIGTERM);
  EXPECT_EQ(server.Wait(20), 0) << server.Log();
}

TEST_F(E2eTest, MessagesOverTheLimitAreRefused) {
  std::vector<std::string> args = ModelArgs();
  // Frames of at most 300 vehicles, whose packed answers fit in 64 KiB.
  args.insert(args.end(), {"--max_message_bytes", "65536", "--stream_max_vehicles", "300"});
  ServerProcess server(args);
  auto stub = server.Stub();
  std::mt19937_64 rng(8);
  v1::BatchPredictRequest request;
  for (int i = 0; i < 100; ++i) *request.add_scenes() = client::GenerateScene(rng);
  ASSERT_GT(request.ByteSizeLong(), 65536u);
  v1::BatchPredictResponse response;
  grpc::ClientContext ctx;
  EXPECT_EQ(stub->BatchPredict(&ctx, request, &response).error_code(),
            grpc::StatusCode::RESOURCE_EXHAUSTED);
}

TEST_F(E2eTest, NoWeightsYetIsUnavailableAndNotServingUntilTheFileArrives) {
  const std::string path = dir_ + "/later.safetensors";
  ServerProcess server({"--model", "later=" + path, "--reload_interval", "50ms"});
  auto stub = server.Stub();
  auto health = grpc::health::v1::Health::NewStub(server.Channel());
  auto health_status = [&] {
    grpc::health::v1::HealthCheckRequest request;
    grpc::health::v1::HealthCheckResponse response;
    grpc::ClientContext ctx;
    EXPECT_TRUE(health->Check(&ctx, request, &response).ok());
    return response.status();
  };
  EXPECT_EQ(health_status(), grpc::health::v1::HealthCheckResponse::NOT_SERVING);
  std::mt19937_64 rng(9);
  v1::PredictRequest request;
  *request.mutable_scene() = client::GenerateScene(rng);
  v1::PredictResponse response;
  {
    grpc::ClientContext ctx;
    grpc::Status status = stub->Predict(&ctx, request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAVAILABLE);
    EXPECT_THAT(status.error_message(), HasSubstr("model 'later' has no weights loaded yet"));
  }
  WriteFile(dir_ + "/tmp", cnn_bytes_);
  std::rename((dir_ + "/tmp").c_str(), path.c_str());
  for (int i = 0; i < 400 && health_status() != grpc::health::v1::HealthCheckResponse::SERVING;
       ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(25));
  }
  EXPECT_EQ(health_status(), grpc::health::v1::HealthCheckResponse::SERVING);
  grpc::ClientContext ctx;
  ASSERT_TRUE(stub->Predict(&ctx, request, &response).ok());
  ExpectSameTrajectory(response.trajectory(), Expected(cnn_, request.scene()));
}

TEST_F(E2eTest, ModelInfoAndMetricsDescribeWhatIsServed) {
  ServerProcess server(ModelArgs());
  auto stub = server.Stub();
  v1::ListModelsResponse list;
  {
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub->ListModels(&ctx, v1::ListModelsRequest(), &list).ok());
  }
  EXPECT_EQ(list.default_model(), "cnn");
  ASSERT_EQ(list.models_size(), 2);
  EXPECT_EQ(list.models(0).name(), "cnn");
  EXPECT_TRUE(list.models(0).is_default());
  EXPECT_TRUE(list.models(0).loaded());
  EXPECT_EQ(list.models(0).version(), Sha256Hex(cnn_bytes_));
  EXPECT_EQ(list.models(0).metadata().at("seed"), "11");
  EXPECT_EQ(list.models(1).architecture(), "fc_lstm");
  EXPECT_EQ(list.models(1).source_path(), dir_ + "/fc.safetensors");
  v1::GetModelInfoRequest info_request;
  info_request.set_model("missing");
  v1::GetModelInfoResponse info;
  grpc::ClientContext ctx;
  EXPECT_EQ(stub->GetModelInfo(&ctx, info_request, &info).error_code(),
            grpc::StatusCode::NOT_FOUND);

  std::mt19937_64 rng(10);
  v1::PredictRequest request;
  *request.mutable_scene() = client::GenerateScene(rng);
  for (int i = 0; i < 3; ++i) {
    v1::PredictResponse response;
    grpc::ClientContext c;
    ASSERT_TRUE(stub->Predict(&c, request, &response).ok());
  }
  const std::string metrics = HttpGet(server.metrics_port(), "/metrics");
  EXPECT_THAT(metrics, HasSubstr("trajpred_requests_total{code=\"OK\",method=\"Predict\"} 3"));
  EXPECT_THAT(
      metrics,
      HasSubstr("trajpred_request_latency_seconds_count{method=\"Predict\",stage=\"compute\"} 3"));
  EXPECT_THAT(metrics, HasSubstr("trajpred_batch_scenes_count"));
  EXPECT_THAT(
      metrics,
      HasSubstr("trajpred_model_version{architecture=\"cnn_lstm\",model=\"cnn\",version=\"" +
                Sha256Hex(cnn_bytes_) + "\"} 1"));
  EXPECT_THAT(metrics, HasSubstr("trajpred_model_reloads_total{model=\"fc\",result=\"ok\"} 1"));
}

TEST_F(E2eTest, BearerTokenIsRequiredWhenConfigured) {
  WriteFile(dir_ + "/token", "s3cret\n");
  std::vector<std::string> args = ModelArgs();
  args.insert(args.end(), {"--auth_token_file", dir_ + "/token"});
  ServerProcess server(args);
  auto stub = server.Stub();
  std::mt19937_64 rng(11);
  v1::PredictRequest request;
  *request.mutable_scene() = client::GenerateScene(rng);
  for (const char* header : {"", "Bearer wrong!", "Bearer s3cret"}) {
    v1::PredictResponse response;
    grpc::ClientContext ctx;
    if (*header) ctx.AddMetadata("authorization", header);
    grpc::Status status = stub->Predict(&ctx, request, &response);
    if (std::string(header) == "Bearer s3cret") {
      EXPECT_TRUE(status.ok()) << status.error_message();
    } else {
      EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAUTHENTICATED) << header;
    }
  }
}

// "Accepted" is a call whose handler ran before the drain: the server logs how many it started and
// finished. Calls whose handler ran during the drain get UNAVAILABLE saying the server is shutting
// down; calls racing the shutdown that the handler never saw fail with UNAVAILABLE or CANCELLED at
// the client; every other one must come back OK.
TEST_F(E2eTest, SigtermUnderLoadCompletesAcceptedCallsAndExitsZero) {
  ServerProcess server(ModelArgs());
  BatchLoad load([&server] { return server.Stub(); });
  load.WaitForOk(20);
  server.Signal(SIGTERM);
  EXPECT_EQ(server.Wait(20), 0) << server.Log();
  load.Stop();
  EXPECT_EQ(load.broken(), 0) << load.first_broken();
  const std::string log = server.Log();
  EXPECT_THAT(log, HasSubstr("drain_started"));
  // The calls before the load (none) plus the load's: every started call finished, OK or drained.
  const std::string handled = std::to_string(load.ok() + load.drained());
  EXPECT_THAT(log, HasSubstr("drained calls_started=" + handled + " calls_finished=" + handled +
                             " calls_cut=0"));
}

}  // namespace
}  // namespace trajpred::testing
