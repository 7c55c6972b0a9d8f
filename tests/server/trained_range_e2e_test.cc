// The trained range end to end: a model freshly trained on synthetic pieces records the range of
// its fitted egos, and the real trajpred-server flags the answers whose ego is outside it in
// every form (Predict and BatchPredict, typed and packed; SceneStream, typed and packed) and
// counts them, while a model whose weights record no range flags nothing.
#include <chrono>
#include <cmath>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "model/core/trained_range.h"
#include "model/training/synthetic_dataset.h"
#include "model/training/trainer.h"
#include "model/weights/model_file.h"
#include "proto/codec/scene_codec.h"
#include "proto/codec/stream_codec.h"
#include "tests/server/server_process.h"
#include "tests/server/test_models.h"
#include "trajpred/v1/stream.grpc.pb.h"

namespace trajpred::testing {
namespace {

namespace v1 = trajpred::v1;
using ::testing::HasSubstr;

constexpr int kSpeed = static_cast<int>(RangeQuantity::kEgoSpeed);
constexpr int kAcceleration = static_cast<int>(RangeQuantity::kEgoAcceleration);
constexpr int kLateral = static_cast<int>(RangeQuantity::kEgoLateralSpeed);

// The ego's motion of a test scene: metres and seconds.
struct Motion {
  double speed;
  double accel;
  double lateral;
};

// Where a vehicle driving `m` is `ago` seconds before now, relative to where it is now.
std::pair<double, double> Back(const Motion& m, double ago) {
  return {-m.lateral * ago, -(m.speed * ago - 0.5 * m.accel * ago * ago)};
}

// Nine vehicles on three lanes 3.7 m apart, 30 m gaps, every one driving `m`; the ego now at
// (5, 1000) m.
v1::Scene SceneOf(const Motion& m) {
  v1::Scene scene;
  for (int s = 0; s < kSlots; ++s) {
    v1::Track* track = scene.add_tracks();
    const double x0 = 5.0 + 3.7 * (s / 3 - 1), y0 = 1000.0 + 30.0 * (s % 3 - 1);
    for (int t = 0; t < kHistoryPoints; ++t) {
      const auto [dx, dy] = Back(m, (kHistoryPoints - 1 - t) * kHistoryStepSeconds);
      v1::Point* p = track->add_points();
      p->set_x(x0 + dx);
      p->set_y(y0 + dy);
    }
  }
  return scene;
}

class TrainedRangeE2eTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    // A vanilla_lstm fitted for one epoch on synthetic pieces, its range recorded as
    // `trajpred train` records it.
    const Dataset data = SyntheticDataset(80, 3);
    TrainOptions o;
    o.arch = Architecture::kVanillaLstm;
    o.epochs = 1;
    absl::StatusOr<TrainResult> trained = Train(data, o);
    ASSERT_TRUE(trained.ok()) << trained.status();
    ASSERT_TRUE(trained->trained_range.has_value());
    trained_bytes_ = new std::string(SerializeModel(
        trained->params, {{kTrainedRangeKey, TrainedRangeJson(*trained->trained_range)}}));
    // The range as the server reads it back (rounded outwards to 0.001).
    absl::StatusOr<LoadedModel> loaded = LoadModelFromBytes(*trained_bytes_);
    ASSERT_TRUE(loaded.ok()) << loaded.status();
    range_ = new TrainedRange(*loaded->trained_range);
  }
  static void TearDownTestSuite() {
    delete range_;
    delete trained_bytes_;
  }

  void SetUp() override {
    ASSERT_NE(range_, nullptr);
    dir_ = MakeTempDir("trained_range");
    WriteFile(dir_ + "/trained.safetensors", *trained_bytes_);
    // The same architecture without the key, as the weights trained before it was recorded.
    WriteFile(dir_ + "/old.safetensors", ModelBytes(Architecture::kVanillaLstm, 5));
    server_ = std::make_unique<ServerProcess>(std::vector<std::string>{
        "--model=trained=" + dir_ + "/trained.safetensors,old=" + dir_ + "/old.safetensors"});
    // The middle of every recorded range, and the same 15 m/s above its fastest.
    const TrainedRange& r = *range_;
    inside_ = {(r.low[kSpeed] + r.high[kSpeed]) / 2,
               (r.low[kAcceleration] + r.high[kAcceleration]) / 2,
               (r.low[kLateral] + r.high[kLateral]) / 2};
    outside_ = inside_;
    outside_.speed = r.high[kSpeed] + 15.0;
  }

  int64_t OutsideCount(const std::string& model) const {
    const std::string metrics = HttpGet(server_->metrics_port(), "/metrics");
    const std::string key = "trajpred_outside_trained_range_total{model=\"" + model + "\"} ";
    const size_t at = metrics.find(key);
    EXPECT_NE(at, std::string::npos) << metrics;
    return at == std::string::npos ? -1 : std::stoll(metrics.substr(at + key.size()));
  }

  void ExpectSpeedExcess(const google::protobuf::RepeatedPtrField<v1::RangeExcess>& excess) {
    ASSERT_EQ(excess.size(), 1);
    EXPECT_EQ(excess[0].quantity(), "ego_speed_mps");
    // The scene's float feet, ego-centred, hold its metres to a few millimetres a second.
    EXPECT_NEAR(excess[0].value(), outside_.speed, 1e-2);
    EXPECT_EQ(excess[0].trained_low(), range_->low[kSpeed]);
    EXPECT_EQ(excess[0].trained_high(), range_->high[kSpeed]);
  }

  static TrainedRange* range_;
  static std::string* trained_bytes_;
  std::string dir_;
  std::unique_ptr<ServerProcess> server_;
  Motion inside_{}, outside_{};
};

TrainedRange* TrainedRangeE2eTest::range_ = nullptr;
std::string* TrainedRangeE2eTest::trained_bytes_ = nullptr;

TEST_F(TrainedRangeE2eTest, UnaryAnswersOutsideTheRangeAreFlaggedInBothFormsAndCounted) {
  auto stub = server_->Stub();
  // The range is in the model's info, as the weights record it.
  {
    v1::GetModelInfoRequest request;
    request.set_model("trained");
    v1::GetModelInfoResponse info;
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub->GetModelInfo(&ctx, request, &info).ok());
    EXPECT_THAT(info.info().metadata().at(kTrainedRangeKey), HasSubstr("\"ego_speed_mps\":["));
  }
  const v1::Scene in = SceneOf(inside_), out = SceneOf(outside_);
  for (bool packed : {false, true}) {
    for (const v1::Scene* scene : {&in, &out}) {
      v1::PredictRequest request;
      request.set_model("trained");
      if (packed) {
        v1::PackedScenes* p = request.mutable_packed_scene();
        p->set_count(1);
        ASSERT_TRUE(api::AppendPackedScene(*scene, p->mutable_xy()).ok());
        request.set_packed_response(true);
      } else {
        *request.mutable_scene() = *scene;
      }
      v1::PredictResponse response;
      grpc::ClientContext ctx;
      ASSERT_TRUE(stub->Predict(&ctx, request, &response).ok());
      EXPECT_EQ(response.outside_trained_range(), scene == &out) << "packed " << packed;
      if (scene == &out) {
        ExpectSpeedExcess(response.range_excess());
      } else {
        EXPECT_EQ(response.range_excess_size(), 0);
      }
    }
  }
  EXPECT_EQ(OutsideCount("trained"), 2);

  // A batch of [inside, outside, malformed]: only the outside answer is flagged.
  v1::Scene malformed = in;
  malformed.mutable_tracks(4)->mutable_points(3)->set_x(std::nan(""));
  const v1::Scene& bad = malformed;
  v1::BatchPredictRequest batch;
  batch.set_model("trained");
  for (const v1::Scene* s : {&in, &out, &bad}) *batch.add_scenes() = *s;
  {
    v1::BatchPredictResponse response;
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub->BatchPredict(&ctx, batch, &response).ok());
    ASSERT_EQ(response.results_size(), 3);
    EXPECT_FALSE(response.results(0).outside_trained_range());
    EXPECT_TRUE(response.results(1).outside_trained_range());
    ExpectSpeedExcess(response.results(1).range_excess());
    EXPECT_TRUE(response.results(2).has_error());
    EXPECT_FALSE(response.results(2).outside_trained_range());
  }
  v1::BatchPredictRequest packed_batch;
  packed_batch.set_model("trained");
  packed_batch.set_packed_response(true);
  packed_batch.mutable_packed_scenes()->set_count(3);
  for (const v1::Scene* s : {&in, &out, &bad}) {
    ASSERT_TRUE(
        api::AppendPackedScene(*s, packed_batch.mutable_packed_scenes()->mutable_xy()).ok());
  }
  {
    v1::BatchPredictResponse response;
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub->BatchPredict(&ctx, packed_batch, &response).ok());
    EXPECT_EQ(response.packed_outside_trained_range(), std::string("\0\1\0", 3));
    EXPECT_EQ(response.packed_errors_size(), 1);
  }
  EXPECT_EQ(OutsideCount("trained"), 4);

  // Weights without the range: the same scene is answered unflagged, and nothing is counted.
  v1::PredictRequest old;
  old.set_model("old");
  *old.mutable_scene() = out;
  v1::PredictResponse response;
  grpc::ClientContext ctx;
  ASSERT_TRUE(stub->Predict(&ctx, old, &response).ok());
  EXPECT_FALSE(response.outside_trained_range());
  EXPECT_EQ(response.range_excess_size(), 0);
  EXPECT_EQ(OutsideCount("old"), 0);
}

TEST_F(TrainedRangeE2eTest, StreamedVehiclesOutsideTheRangeAreFlaggedInBothForms) {
  auto stub = v1::SceneStream::NewStub(server_->Channel());
  int64_t flagged = 0;
  for (bool packed : {false, true}) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
    auto stream = stub->StreamScene(&ctx);
    v1::StreamRequest config;
    config.mutable_config()->set_model("trained");
    config.mutable_config()->set_packed_results(packed);
    ASSERT_TRUE(stream->Write(config));
    // Vehicle 1 drives the range's middle in lane 1, vehicle 2 too fast in lane 2; 3.2 s of
    // frames at 5 Hz, each result read before the next frame is sent.
    v1::FrameResult last;
    for (int k = 0; k <= kHistoryPoints; ++k) {
      const double ago = (kHistoryPoints - k) * kHistoryStepSeconds;
      v1::StreamRequest frame;
      frame.mutable_frame()->set_frame_id(k);
      frame.mutable_frame()->set_time_us(static_cast<int64_t>(k) * 200'000);
      for (int id : {1, 2}) {
        const auto [dx, dy] = Back(id == 1 ? inside_ : outside_, ago);
        v1::VehicleObservation* v = frame.mutable_frame()->add_vehicles();
        v->set_id(id);
        v->set_lane(id);
        v->set_x(3.7 * id + dx);
        v->set_y(500.0 + dy);
      }
      ASSERT_TRUE(stream->Write(frame));
      ASSERT_TRUE(stream->Read(&last));
      ASSERT_FALSE(last.has_error()) << last.error().message();
      for (const v1::VehiclePrediction& p : last.predictions())
        flagged += p.outside_trained_range();
      for (char f : last.packed_predictions().outside_trained_range()) flagged += f != 0;
    }
    stream->WritesDone();
    ASSERT_TRUE(stream->Finish().ok());
    if (packed) {
      EXPECT_EQ(last.packed_predictions().outside_trained_range(), std::string("\0\1", 2));
      ASSERT_TRUE(api::UnpackFrameResult(&last).ok());
    }
    ASSERT_EQ(last.predictions_size(), 2);
    EXPECT_FALSE(last.predictions(0).outside_trained_range());
    EXPECT_EQ(last.predictions(0).range_excess_size(), 0);
    EXPECT_TRUE(last.predictions(1).outside_trained_range());
    ASSERT_EQ(last.predictions(1).range_excess_size(), 1);
    EXPECT_EQ(last.predictions(1).range_excess(0).quantity(), "ego_speed_mps");
    if (!packed) ExpectSpeedExcess(last.predictions(1).range_excess());
  }
  EXPECT_GE(flagged, 2);
  EXPECT_EQ(OutsideCount("trained"), flagged);
}

}  // namespace
}  // namespace trajpred::testing
