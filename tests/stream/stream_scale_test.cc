// SceneStream at scale against the real trajpred-server: a large frame split over the workers
// answers bit for bit what one forward pass over its scenes gives, unary calls keep short
// deadlines while streams send 5,000-vehicle frames, and SIGTERM ends open streams UNAVAILABLE
// (the frame in flight answered first) well inside a long grace period. A frame whose answer is
// over the message limit is a frame error, not the end of its stream.
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <memory>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "client/generated_scenes.h"
#include "gmock/gmock.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "model/weights/model_file.h"
#include "proto/codec/scene_codec.h"
#include "proto/codec/stream_codec.h"
#include "server/stream/stream_tracks.h"
#include "tests/stream/stream_server_test.h"
#include "trajpred/v1/stream.grpc.pb.h"

namespace trajpred::testing {
namespace {

namespace v1 = trajpred::v1;
using ::testing::HasSubstr;
using Clock = std::chrono::steady_clock;

constexpr int64_t kStepUs = 200'000;  // 5 Hz: frame 15 is the first with a full 3 s history

// `vehicles` on 8 lanes, 20 m apart, at 25 m/s, with a little lateral sway so that the scenes
// differ; the same ids in every frame.
v1::SceneFrame BigFrame(int64_t frame_id, int vehicles) {
  v1::SceneFrame f;
  f.set_frame_id(frame_id);
  f.set_time_us(frame_id * kStepUs);
  const double t = static_cast<double>(frame_id * kStepUs) / 1e6;
  for (int i = 0; i < vehicles; ++i) {
    const int lane = 1 + i % 8;
    const int k = i / 8;
    v1::VehicleObservation* v = f.add_vehicles();
    v->set_id(1 + i);
    v->set_lane(lane);
    v->set_x(3.7 * lane + 0.3 * std::sin(0.7 * t + i));
    v->set_y(20.0 * k + 1.5 * lane + (25.0 + 0.01 * (i % 97)) * t);
  }
  return f;
}

class StreamScale : public StreamServerTest {
 protected:
  // The fixture's server, taking frames of up to 5,000 vehicles.
  void StartBigServer(std::vector<std::string> extra) {
    extra.insert(extra.begin(), {"--stream_max_vehicles", "5000"});
    StartServer(extra);
  }
  // Frames 0..last in lockstep; the last result.
  static v1::FrameResult Lockstep(Stream& s, int64_t last, int vehicles) {
    v1::FrameResult r;
    for (int64_t f = 0; f <= last; ++f) {
      EXPECT_TRUE(Send(s, BigFrame(f, vehicles))) << f;
      EXPECT_TRUE(s.Read(&r)) << f;
      EXPECT_FALSE(r.has_error()) << r.error().message();
    }
    return r;
  }
};

TEST_F(StreamScale, AFrameSplitOverTheWorkersIsBitIdenticalToOneForwardPass) {
  StartBigServer({});
  constexpr int kVehicles = 2000;
  constexpr int64_t kLast = 17;
  grpc::ClientContext ctx;
  std::unique_ptr<Stream> stream = Open(&ctx, 120);
  const v1::FrameResult served = Lockstep(*stream, kLast, kVehicles);
  stream->WritesDone();
  ASSERT_TRUE(stream->Finish().ok());

  // The same frames through the tracks and one Predict over every scene of the last one.
  server::StreamTracksOptions options;
  options.max_vehicles = kVehicles;
  server::StreamTracks tracks(options);
  for (int64_t f = 0; f <= kLast; ++f) {
    server::StreamFrameIn in;
    ASSERT_TRUE(api::DecodeFrame(BigFrame(f, kVehicles), kVehicles, &in).ok());
    ASSERT_TRUE(tracks.Ingest(in).ok());
  }
  const server::StreamBatch batch = tracks.Build();
  const int n = static_cast<int>(batch.scene_of.size());
  ASSERT_GT(n, 1000) << "too few complete vehicles to split";
  absl::StatusOr<LoadedModel> model = LoadModelFile(model_path_);
  ASSERT_TRUE(model.ok()) << model.status();
  std::vector<float> futures(static_cast<size_t>(n) * kFutureFloats);
  ASSERT_TRUE(model->predictor->Predict(batch.scenes, absl::MakeSpan(futures)).ok());

  ASSERT_EQ(served.predictions_size(), n);
  for (int k = 0; k < n; ++k) {
    const server::StreamVehicleScene& v = batch.vehicles[batch.scene_of[k]];
    const v1::VehiclePrediction& p = served.predictions(k);
    ASSERT_EQ(p.vehicle_id(), v.vehicle_id);
    v1::Trajectory want;
    api::DecodeFuture(futures.data() + static_cast<size_t>(k) * kFutureFloats,
                      api::EgoOrigin{v.origin_x, v.origin_y}, &want);
    ASSERT_EQ(p.future().points_size(), want.points_size());
    for (int t = 0; t < want.points_size(); ++t) {
      // Exact: the split must not change a bit.
      ASSERT_EQ(p.future().points(t).x(), want.points(t).x()) << "vehicle " << v.vehicle_id;
      ASSERT_EQ(p.future().points(t).y(), want.points(t).y()) << "vehicle " << v.vehicle_id;
    }
  }
}

// The server's message limit of 32 KiB holds the packed answer to its largest frame (150
// vehicles: start-up checks that), not their typed answer once they are predicted.
TEST_F(StreamScale, AnAnswerOverTheMessageLimitIsAFrameErrorAndTheStreamKeepsItsTracks) {
  StartServer({"--max_message_bytes", "32768", "--stream_max_vehicles", "150"});
  constexpr int kVehicles = 150;
  grpc::ClientContext ctx;
  std::unique_ptr<Stream> stream = Open(&ctx);
  v1::FrameResult r;
  for (int64_t f = 0; f < 15; ++f) {
    ASSERT_TRUE(Send(*stream, BigFrame(f, kVehicles)));
    ASSERT_TRUE(stream->Read(&r)) << f;
    ASSERT_FALSE(r.has_error()) << r.error().message();
  }
  for (int64_t f = 15; f < 18; ++f) {
    ASSERT_TRUE(Send(*stream, BigFrame(f, kVehicles)));
    // gRPC ended the whole stream RESOURCE_EXHAUSTED here when the answer went out as it was.
    ASSERT_TRUE(stream->Read(&r)) << "frame " << f << ": " << stream->Finish().error_message();
    EXPECT_EQ(r.frame_id(), f);
    ASSERT_TRUE(r.has_error()) << f;
    EXPECT_EQ(r.error().code(), static_cast<int>(grpc::StatusCode::RESOURCE_EXHAUSTED));
    EXPECT_THAT(r.error().message(),
                HasSubstr(absl::StrCat("frame ", f, ": its answer for ", kVehicles, " vehicles")));
    EXPECT_THAT(r.error().message(),
                HasSubstr("more than this server's message limit of 32768 (--max_message_bytes)"));
    EXPECT_EQ(r.predictions_size(), 0);
    EXPECT_EQ(r.tracked_vehicles(), kVehicles);
  }
  // The tracks were kept: a smaller frame of the same vehicles is predicted at once.
  ASSERT_TRUE(Send(*stream, BigFrame(18, 48)));
  ASSERT_TRUE(stream->Read(&r));
  ASSERT_FALSE(r.has_error()) << r.error().message();
  EXPECT_GT(r.predictions_size(), 10);
  stream->WritesDone();
  EXPECT_TRUE(stream->Finish().ok());
  const std::string metrics = HttpGet(server_->metrics_port(), "/metrics");
  EXPECT_THAT(metrics, HasSubstr("\ntrajpred_stream_results_too_large_total 3\n"));
  EXPECT_THAT(server_->Log(), HasSubstr("stream_result_too_large frame=15 vehicles=150 bytes="));

  // The packed answers to the same frames fit.
  grpc::ClientContext packed_ctx;
  std::unique_ptr<Stream> packed = Open(&packed_ctx);
  v1::StreamRequest config;
  config.mutable_config()->set_packed_results(true);
  config.mutable_config()->set_packed_incomplete(true);
  ASSERT_TRUE(packed->Write(config));
  r = Lockstep(*packed, 17, kVehicles);
  EXPECT_EQ(r.packed_predictions().count(), 100);  // the rest lack a neighbour
  packed->WritesDone();
  EXPECT_TRUE(packed->Finish().ok());
}

// One real-size frame: 80,000 vehicles in one lane, sent packed, whose typed list of incomplete
// vehicles (six empty slots each, ~230 bytes) is over the default 16 MiB; packed it is 3.5 MB.
TEST_F(StreamScale, ARealSizeFrameWhoseTypedAnswerIsOver16MiBIsAFrameError) {
  StartServer({"--stream_max_vehicles", "80000"});
  constexpr int kVehicles = 80'000;
  auto frame = [](int64_t frame_id, int vehicles) {
    v1::SceneFrame f;
    f.set_frame_id(frame_id);
    f.set_time_us(frame_id * kStepUs);
    for (int i = 0; i < vehicles; ++i) {
      api::AppendPackedVehicle({1 + i, 1, 3.7, 10.0 * i + 5.0 * frame_id},
                               f.mutable_packed_vehicles());
    }
    return f;
  };
  for (const bool packed_incomplete : {false, true}) {
    grpc::ClientContext ctx;
    std::unique_ptr<Stream> stream = Open(&ctx);
    v1::StreamRequest config;
    config.mutable_config()->set_packed_incomplete(packed_incomplete);
    ASSERT_TRUE(stream->Write(config));
    v1::FrameResult r;
    ASSERT_TRUE(Send(*stream, frame(0, kVehicles)));
    ASSERT_TRUE(stream->Read(&r)) << stream->Finish().error_message();
    if (packed_incomplete) {
      EXPECT_FALSE(r.has_error()) << r.error().message();
      EXPECT_EQ(r.packed_incomplete().count(), kVehicles);
    } else {
      ASSERT_TRUE(r.has_error());
      EXPECT_EQ(r.error().code(), static_cast<int>(grpc::StatusCode::RESOURCE_EXHAUSTED));
      EXPECT_THAT(r.error().message(), HasSubstr("frame 0: its answer for 80000 vehicles takes "));
      EXPECT_THAT(r.error().message(), HasSubstr("message limit of 16777216"));
      EXPECT_EQ(r.tracked_vehicles(), kVehicles);
    }
    // The stream goes on.
    ASSERT_TRUE(Send(*stream, frame(1, 100)));
    ASSERT_TRUE(stream->Read(&r));
    EXPECT_FALSE(r.has_error()) << r.error().message();
    stream->WritesDone();
    EXPECT_TRUE(stream->Finish().ok());
  }
}

TEST_F(StreamScale, UnaryPredictsKeepShortDeadlinesWhileStreamsSendHugeFrames) {
  StartBigServer({});
  constexpr int kVehicles = 5000;
  std::atomic<bool> stop{false};
  std::atomic<int64_t> predicted_frames{0};
  std::vector<std::thread> streams;
  for (int s = 0; s < 2; ++s) {
    streams.emplace_back([&] {
      grpc::ClientContext ctx;
      std::unique_ptr<Stream> stream = Open(&ctx, 120);
      // Frames at 10 Hz, as a traffic centre sends them; results read on another thread.
      std::thread reader([&] {
        v1::FrameResult r;
        while (stream->Read(&r)) {
          if (r.predictions_size() > 0) predicted_frames.fetch_add(1);
        }
      });
      auto next = Clock::now();
      for (int64_t f = 0; !stop.load(); ++f) {
        if (!Send(*stream, BigFrame(f, kVehicles))) break;
        next += std::chrono::milliseconds(100);
        std::this_thread::sleep_until(next);
      }
      stream->WritesDone();
      reader.join();
      stream->Finish();
    });
  }
  // Wait until the frames have their history and are being predicted.
  const auto warm_until = Clock::now() + std::chrono::seconds(60);
  while (predicted_frames.load() == 0 && Clock::now() < warm_until) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_GT(predicted_frames.load(), 0) << "no 5,000-vehicle frame was predicted in 60 s";

  auto stub = server_->Stub();
  std::mt19937_64 rng(3);
  int ok = 0, failed = 0;
  std::string first_failure;
  const auto until = Clock::now() + std::chrono::seconds(5);
  while (Clock::now() < until) {
    v1::PredictRequest request;
    *request.mutable_scene() = client::GenerateScene(rng);
    v1::PredictResponse response;
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(500));
    const grpc::Status status = stub->Predict(&ctx, request, &response);
    if (status.ok()) {
      ++ok;
    } else if (++failed == 1) {
      first_failure = status.error_message();
    }
  }
  const int64_t frames_during = predicted_frames.load();
  stop.store(true);
  for (std::thread& t : streams) t.join();
  EXPECT_GT(ok, 20);
  // On a machine shared with other jobs a rare miss is scheduling, not the design.
  EXPECT_LE(failed, ok / 20) << ok << " ok, " << failed << " failed, first: " << first_failure;
  EXPECT_GT(frames_during, 1) << "the streams stalled instead of being served alongside";
  RecordProperty("unary_ok", ok);
  RecordProperty("unary_failed", failed);
}

TEST_F(StreamScale, SigtermEndsOpenStreamsUnavailableAfterTheirFrameInFlight) {
  StartBigServer({"--grace_period=60s"});
  constexpr int kVehicles = 2000;
  // An idle stream: its history, then nothing.
  grpc::ClientContext idle_ctx;
  std::unique_ptr<Stream> idle = Open(&idle_ctx, 120);
  Lockstep(*idle, 3, 50);
  // A busy one: full histories, then a frame that is computing when the signal comes.
  grpc::ClientContext busy_ctx;
  std::unique_ptr<Stream> busy = Open(&busy_ctx, 120);
  Lockstep(*busy, 15, kVehicles);
  ASSERT_TRUE(Send(*busy, BigFrame(16, kVehicles)));
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  const auto start = Clock::now();
  server_->Signal(SIGTERM);

  v1::FrameResult r;
  ASSERT_TRUE(busy->Read(&r)) << "the frame in flight was not answered";
  EXPECT_EQ(r.frame_id(), 16);
  EXPECT_FALSE(r.has_error()) << r.error().message();
  EXPECT_GT(r.predictions_size(), 1000);
  EXPECT_FALSE(busy->Read(&r));
  for (Stream* s : {busy.get(), idle.get()}) {
    const grpc::Status status = s->Finish();
    EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAVAILABLE) << status.error_message();
    EXPECT_THAT(status.error_message(), HasSubstr("shutting down"));
    EXPECT_THAT(status.error_message(), HasSubstr("reconnect"));
  }
  EXPECT_EQ(server_->Wait(30), 0) << server_->Log();
  const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
  EXPECT_LT(seconds, 10) << "the drain waited for the grace period";
  const std::string log = server_->Log();
  EXPECT_THAT(log, HasSubstr("streams_open=2"));
  EXPECT_THAT(log, HasSubstr("streams_open_at_drain=2"));
  EXPECT_THAT(log, HasSubstr("streams_ended_in_drain=2"));
}

}  // namespace
}  // namespace trajpred::testing
