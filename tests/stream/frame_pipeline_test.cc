// The frame pipeline in-process (runs under TSan): a frame's chunks through the gate and the
// inference queue come back as one forward pass over its scenes would answer, the fallback
// answers the incomplete vehicles, a frame whose jobs are dropped is refused naming itself, and
// one whose answer is over the message limit is refused naming the limits.
// The chunk gate alone: at most its slots run, in arrival order, without recursion.
#include "server/stream/frame_pipeline.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <future>
#include <optional>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "model/core/predictor.h"
#include "model/weights/model_file.h"
#include "prometheus/metric_family.h"
#include "proto/codec/scene_codec.h"
#include "proto/codec/stream_codec.h"
#include "server/rpc_common.h"
#include "server/stream/chunk_gate.h"
#include "tests/server/test_models.h"

namespace trajpred::server {
namespace {

namespace v1 = trajpred::v1;
using ::testing::HasSubstr;

TEST(ChunkGateTest, AtMostItsSlotsRunAndTheRestWaitInOrder) {
  ChunkGate gate(2);
  std::vector<int> started;
  for (int k = 0; k < 5; ++k) gate.Enter([&started, k] { started.push_back(k); });
  EXPECT_EQ(started, (std::vector<int>{0, 1}));
  gate.Release();
  EXPECT_EQ(started, (std::vector<int>{0, 1, 2}));
  gate.Release();
  gate.Release();
  EXPECT_EQ(started, (std::vector<int>{0, 1, 2, 3, 4}));
  gate.Release();
  gate.Release();  // every slot free again
  gate.Enter([&started] { started.push_back(5); });
  gate.Enter([&started] { started.push_back(6); });
  gate.Enter([&started] { started.push_back(7); });
  EXPECT_EQ(started.size(), 7u);
}

// A chunk refused by the queue releases its slot inside its own submit: the waiting chunks then
// run one after the other, not each inside the previous one.
TEST(ChunkGateTest, AChunkReleasedInsideItsSubmitDoesNotNest) {
  ChunkGate gate(1);
  gate.Enter([] {});  // holds the only slot
  int depth = 0, deepest = 0, ran = 0;
  constexpr int kChunks = 10000;
  for (int k = 0; k < kChunks; ++k) {
    gate.Enter([&] {
      deepest = std::max(deepest, ++depth);
      ++ran;
      gate.Release();
      --depth;
    });
  }
  EXPECT_EQ(ran, 0);
  gate.Release();
  EXPECT_EQ(ran, kChunks);
  EXPECT_EQ(deepest, 1);
}

TEST(ChunkGateTest, GatesOnOneThreadDoNotHoldEachOtherUp) {
  ChunkGate outer(1), inner(1);
  int inner_ran = 0;
  inner.Enter([] {});  // holds inner's slot
  inner.Enter([&] { ++inner_ran; });
  // Releasing the inner gate from inside the outer gate's submit runs the inner chunk at once.
  outer.Enter([&] { inner.Release(); });
  EXPECT_EQ(inner_ran, 1);
}

constexpr int64_t kStepUs = 200'000;

// 8 lanes × 8 rows, 20 m apart, at 25 m/s with a little sway: after 3 s the middle 6 × 6 have
// complete neighbourhoods, the edges only their own history.
StreamFrameIn Traffic(int64_t frame_id) {
  StreamFrameIn f;
  f.frame_id = frame_id;
  f.time_us = frame_id * kStepUs;
  const double t = static_cast<double>(f.time_us) / 1e6;
  for (int i = 0; i < 64; ++i) {
    const int lane = 1 + i % 8;
    f.vehicles.push_back({1 + i, lane, 3.7 * lane + 0.3 * std::sin(0.7 * t + i),
                          20.0 * (i / 8) + (25.0 + 0.01 * i) * t});
  }
  return f;
}

std::shared_ptr<const ServedModel> Serve(const char* name, LoadedModel model) {
  return std::make_shared<ServedModel>(ServedModel{name, "", absl::Now(), std::move(model)});
}

double Counter(const Metrics& metrics, const std::string& name) {
  for (const prometheus::MetricFamily& family : metrics.registry()->Collect()) {
    if (family.name == name) return family.metric.at(0).counter.value;
  }
  ADD_FAILURE() << "no metric " << name;
  return -1;
}

class FramePipelineTest : public ::testing::Test {
 protected:
  FramePipelineTest() {
    StreamTracks tracks;
    for (int64_t f = 0; f <= 17; ++f) EXPECT_TRUE(tracks.Ingest(Traffic(f)).ok());
    snapshot_ = tracks.Snapshot();
    batch_ = BuildStreamBatch(snapshot_, SlotUse::kCompleteScenes);
    absl::StatusOr<LoadedModel> cnn =
        LoadModelFromBytes(testing::ModelBytes(Architecture::kCnnLstm, 7));
    EXPECT_TRUE(cnn.ok()) << cnn.status();
    model_ = Serve("cnn", *std::move(cnn));
    fallback_ = Serve("cv", LoadedModel{Architecture::kConstantVelocity,
                                        MakeConstantVelocityPredictor(),
                                        {},
                                        "builtin",
                                        Precision::kFp32,
                                        std::nullopt});
  }

  // `snapshot_` through a pipeline of `chunk_scenes`, in `form`.
  v1::FrameResult Predict(int chunk_scenes, bool with_fallback, api::ResultForm form = {},
                          std::function<bool()> cancelled = nullptr) {
    InferenceQueue queue(InferenceQueue::Options{});
    FramePipeline pipeline(&queue, &metrics_, chunk_scenes, max_result_bytes_);
    std::promise<v1::FrameResult> answered;
    StreamFrame frame;
    frame.snapshot = snapshot_;
    frame.model = model_;
    if (with_fallback) frame.fallback = fallback_;
    frame.form = form;
    frame.result.set_frame_id(snapshot_.frame_id);
    FillModelRef(*model_, frame.result.mutable_model());
    frame.arrived = absl::Now();
    frame.cancelled = std::move(cancelled);
    frame.done = [&answered](v1::FrameResult r) { answered.set_value(std::move(r)); };
    pipeline.Predict(std::move(frame));
    return answered.get_future().get();
  }

  // What `model`'s one forward pass over `scenes` answers, in the caller's frame.
  std::vector<v1::Trajectory> Expected(const ServedModel& model, const std::vector<float>& scenes,
                                       const std::vector<int>& vehicle_of) const {
    std::vector<float> futures(vehicle_of.size() * kFutureFloats);
    EXPECT_TRUE(model.model.predictor->Predict(scenes, absl::MakeSpan(futures)).ok());
    std::vector<v1::Trajectory> out(vehicle_of.size());
    for (size_t k = 0; k < vehicle_of.size(); ++k) {
      const StreamVehicleScene& v = batch_.vehicles[vehicle_of[k]];
      api::DecodeFuture(futures.data() + k * kFutureFloats, {v.origin_x, v.origin_y}, &out[k]);
    }
    return out;
  }

  int64_t max_result_bytes_ = int64_t{16} << 20;
  Metrics metrics_;
  StreamSnapshot snapshot_;
  StreamBatch batch_;
  std::shared_ptr<const ServedModel> model_;
  std::shared_ptr<const ServedModel> fallback_;
};

TEST_F(FramePipelineTest, ChunksOfAMultipleOf64AnswerAsOneForwardPassToTheBit) {
  ASSERT_EQ(batch_.scene_of.size(), 36u);
  const std::vector<v1::Trajectory> want = Expected(*model_, batch_.scenes, batch_.scene_of);
  for (int chunk : {64, 128}) {
    const v1::FrameResult r = Predict(chunk, /*with_fallback=*/false);
    ASSERT_FALSE(r.has_error()) << r.error().message();
    ASSERT_EQ(r.predictions_size(), 36) << chunk;
    EXPECT_EQ(r.incomplete_size(), 28) << chunk;
    for (int k = 0; k < 36; ++k) {
      EXPECT_EQ(r.predictions(k).vehicle_id(), batch_.vehicles[batch_.scene_of[k]].vehicle_id);
      EXPECT_EQ(r.predictions(k).model().name(), "cnn");
      EXPECT_EQ(r.predictions(k).future().SerializeAsString(), want[k].SerializeAsString())
          << "chunk " << chunk << ", scene " << k;
    }
  }
}

TEST_F(FramePipelineTest, SmallChunksAreReassembledInTheFramesOrder) {
  const std::vector<v1::Trajectory> want = Expected(*model_, batch_.scenes, batch_.scene_of);
  const v1::FrameResult r = Predict(5, /*with_fallback=*/false);
  ASSERT_EQ(r.predictions_size(), 36);
  for (int k = 0; k < 36; ++k) {
    for (int t = 0; t < kFuturePoints; ++t) {
      // Other batch sizes may round differently, never by a misplaced scene's metres.
      ASSERT_NEAR(r.predictions(k).future().points(t).x(), want[k].points(t).x(), 1e-4) << k;
      ASSERT_NEAR(r.predictions(k).future().points(t).y(), want[k].points(t).y(), 1e-4) << k;
    }
  }
}

TEST_F(FramePipelineTest, TheFallbackAnswersTheIncompleteVehiclesWithAnEgoHistory) {
  ASSERT_EQ(batch_.ego_scene_of.size(), 28u);
  const std::vector<v1::Trajectory> want =
      Expected(*fallback_, batch_.ego_scenes, batch_.ego_scene_of);
  const double predicted_before = Counter(metrics_, "trajpred_stream_frames_predicted_total");
  const v1::FrameResult typed = Predict(128, /*with_fallback=*/true);
  ASSERT_EQ(typed.predictions_size(), 64);
  int fallback_rows = 0;
  for (const v1::VehiclePrediction& p : typed.predictions()) {
    if (!p.fallback()) continue;
    const int k = fallback_rows++;
    EXPECT_EQ(p.vehicle_id(), batch_.vehicles[batch_.ego_scene_of[k]].vehicle_id);
    EXPECT_EQ(p.model().name(), "cv");
    EXPECT_EQ(p.future().SerializeAsString(), want[k].SerializeAsString()) << k;
  }
  EXPECT_EQ(fallback_rows, 28);
  EXPECT_EQ(Counter(metrics_, "trajpred_stream_frames_predicted_total"), predicted_before + 1);

  // The packed form carries the same answers.
  v1::FrameResult packed = Predict(128, /*with_fallback=*/true, {true, true});
  ASSERT_TRUE(packed.has_packed_predictions());
  ASSERT_TRUE(api::UnpackFrameResult(&packed).ok());
  EXPECT_EQ(packed.SerializeAsString(), typed.SerializeAsString());
}

TEST_F(FramePipelineTest, AFrameWhoseJobsAreDroppedIsRefusedNamingItself) {
  const double refused_before = Counter(metrics_, "trajpred_stream_frames_refused_total");
  const v1::FrameResult r = Predict(16, /*with_fallback=*/true, {}, [] { return true; });
  ASSERT_TRUE(r.has_error());
  EXPECT_EQ(r.error().code(), static_cast<int>(absl::StatusCode::kCancelled));
  EXPECT_THAT(r.error().message(), HasSubstr("frame 17: "));
  EXPECT_EQ(r.predictions_size(), 0);
  EXPECT_EQ(r.incomplete_size(), 0);
  EXPECT_EQ(Counter(metrics_, "trajpred_stream_frames_refused_total"), refused_before + 1);
}

TEST_F(FramePipelineTest, AnAnswerOverTheMessageLimitIsAFrameErrorNamingTheLimits) {
  const v1::FrameResult typed = Predict(128, /*with_fallback=*/true);
  ASSERT_FALSE(typed.has_error()) << typed.error().message();
  const int64_t bytes = static_cast<int64_t>(typed.ByteSizeLong());

  // At the limit the answer is sent as it is.
  max_result_bytes_ = bytes;
  EXPECT_EQ(Predict(128, /*with_fallback=*/true).SerializeAsString(), typed.SerializeAsString());

  // One byte over, the frame keeps its header and gets an error naming the sizes and the flag.
  max_result_bytes_ = bytes - 1;
  const double predicted = Counter(metrics_, "trajpred_stream_frames_predicted_total");
  const double refused = Counter(metrics_, "trajpred_stream_frames_refused_total");
  const v1::FrameResult r = Predict(128, /*with_fallback=*/true);
  ASSERT_TRUE(r.has_error());
  EXPECT_EQ(r.error().code(), static_cast<int>(absl::StatusCode::kResourceExhausted));
  EXPECT_THAT(r.error().message(),
              HasSubstr(absl::StrCat("frame 17: its answer for 64 vehicles takes ", bytes,
                                     " bytes, more than this server's message limit of ", bytes - 1,
                                     " (--max_message_bytes)")));
  EXPECT_THAT(r.error().message(), HasSubstr("packed_results"));
  EXPECT_EQ(r.frame_id(), 17);
  EXPECT_EQ(r.model().name(), "cnn");
  EXPECT_EQ(r.predictions_size(), 0);
  EXPECT_EQ(r.incomplete_size(), 0);
  EXPECT_EQ(Counter(metrics_, "trajpred_stream_frames_refused_total"), refused + 1);
  EXPECT_EQ(Counter(metrics_, "trajpred_stream_results_too_large_total"), 1);
  EXPECT_EQ(Counter(metrics_, "trajpred_stream_frames_predicted_total"), predicted);

  // The packed form of the same answers fits.
  const v1::FrameResult packed = Predict(128, /*with_fallback=*/true, {true, true});
  EXPECT_FALSE(packed.has_error()) << packed.error().message();
  EXPECT_EQ(packed.packed_predictions().count(), 64);
}

TEST_F(FramePipelineTest, AFrameWithNothingToComputeIsAnsweredAtOnce) {
  StreamTracks tracks;
  ASSERT_TRUE(tracks.Ingest(Traffic(0)).ok());
  snapshot_ = tracks.Snapshot();  // no history yet: every vehicle incomplete, none with an ego
  const v1::FrameResult r = Predict(128, /*with_fallback=*/true);
  ASSERT_FALSE(r.has_error()) << r.error().message();
  EXPECT_EQ(r.predictions_size(), 0);
  ASSERT_EQ(r.incomplete_size(), 64);
  // Vehicle 28 (lane 4, row 3) has all eight neighbours, but none has a history yet.
  EXPECT_EQ(r.incomplete(27).vehicle_id(), 28);
  EXPECT_THAT(r.incomplete(27).reason(), HasSubstr("history"));
}

}  // namespace
}  // namespace trajpred::server
