// The stream replayer against a scripted SceneStream service on 127.0.0.1: each of its streams
// answers a given number of frames and then ends UNAVAILABLE, as a replica that stops does, so
// that every reconnect path can be taken on purpose.
#include "client/replay_stream.h"

#include <chrono>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "model/core/scene_layout.h"
#include "proto/codec/stream_codec.h"
#include "tests/client/replay_traffic.h"
#include "tests/server/test_models.h"
#include "trajpred/v1/stream.grpc.pb.h"

namespace trajpred::client {
namespace {

namespace v1 = trajpred::v1;
using ::testing::ElementsAre;
using ::testing::HasSubstr;

// What the service saw of one stream.
struct SeenStream {
  v1::StreamConfig config;
  std::vector<int64_t> frames;
  std::vector<int> vehicles;  // per frame
  bool packed = true;         // every frame's vehicles came packed
};

enum class Answers { kTyped, kPacked, kMalformedPacked, kShortFutures };

class ScriptedStreams final : public v1::SceneStream::Service {
 public:
  // Stream i answers break_after[i] frames, reads one more and ends UNAVAILABLE; streams past
  // the script answer every frame. Every vehicle of a frame is predicted by the model, its future
  // the recorded one.
  ScriptedStreams(const Recording& rec, std::vector<int> break_after, Answers answers)
      : rec_(rec), break_after_(std::move(break_after)), answers_(answers) {}

  grpc::Status StreamScene(
      grpc::ServerContext*,
      grpc::ServerReaderWriter<v1::FrameResult, v1::StreamRequest>* stream) override {
    v1::StreamRequest request;
    if (!stream->Read(&request) || !request.has_config()) {
      return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "no config");
    }
    size_t index;
    {
      std::lock_guard<std::mutex> lock(mu_);
      index = seen_.size();
      seen_.push_back({request.config(), {}, {}, true});
    }
    const int answer_limit = index < break_after_.size() ? break_after_[index] : -1;
    for (int answered = 0; stream->Read(&request); ++answered) {
      const v1::SceneFrame& frame = request.frame();
      std::vector<int32_t> ids;
      if (frame.has_packed_vehicles()) {
        for (int i = 0; i < frame.packed_vehicles().count(); ++i) {
          ids.push_back(api::PackedVehicleAt(frame.packed_vehicles(), i).id);
        }
      } else {
        for (const v1::VehicleObservation& v : frame.vehicles()) ids.push_back(v.id());
      }
      {
        std::lock_guard<std::mutex> lock(mu_);
        seen_[index].frames.push_back(frame.frame_id());
        seen_[index].vehicles.push_back(static_cast<int>(ids.size()));
        seen_[index].packed = seen_[index].packed && frame.has_packed_vehicles();
      }
      if (answered == answer_limit) {
        return grpc::Status(grpc::StatusCode::UNAVAILABLE, "the replica is stopping");
      }
      if (!stream->Write(Answer(frame.frame_id(), ids))) break;
    }
    return grpc::Status::OK;
  }

  std::vector<SeenStream> seen() const {
    std::lock_guard<std::mutex> lock(mu_);
    return seen_;
  }

 private:
  v1::FrameResult Answer(int64_t frame, const std::vector<int32_t>& ids) const {
    v1::FrameResult r;
    r.set_frame_id(frame);
    r.mutable_model()->set_name("m");
    for (int32_t id : ids) {
      const Track* t = rec_.FindTrack(id);
      if (t == nullptr || !t->has_frame(static_cast<int32_t>(frame) + kFutureFrames)) continue;
      v1::VehiclePrediction p = testing::RecordedFuture(rec_, id, static_cast<int32_t>(frame));
      *p.mutable_model() = r.model();
      if (answers_ == Answers::kShortFutures) p.mutable_future()->mutable_points()->RemoveLast();
      *r.add_predictions() = p;
    }
    if (answers_ == Answers::kPacked) {
      // Packed about the origin (0, 0): the floats are the metres divided back into feet.
      std::vector<float> future(kFutureFloats);
      for (const v1::VehiclePrediction& p : r.predictions()) {
        for (int k = 0; k < kFuturePoints; ++k) {
          future[FutureIndex(k, 0)] = static_cast<float>(p.future().points(k).x() / kMetresPerFoot);
          future[FutureIndex(k, 1)] = static_cast<float>(p.future().points(k).y() / kMetresPerFoot);
        }
        api::AppendPackedPrediction(p.vehicle_id(), future.data(), {}, p.neighbour_ids().data(),
                                    false, kAllSlots, 0, r.mutable_packed_predictions());
      }
      r.clear_predictions();
    } else if (answers_ == Answers::kMalformedPacked) {
      r.mutable_packed_predictions()->set_count(2);
    }
    return r;
  }

  const Recording& rec_;
  const std::vector<int> break_after_;
  const Answers answers_;
  mutable std::mutex mu_;
  std::vector<SeenStream> seen_;
};

// Three lanes of four vehicles over frames 0–99; frames 10–29 are replayed.
class ReplayStreamTest : public ::testing::Test {
 protected:
  ReplayStreamTest()
      : file_(testing::StraightRoad(3, 4, 99)), rec_(file_.recordings.at(0)), frames_(rec_) {
    options_.frames = {10, 29};
    options_.rate = *ReplayRate::Parse("lockstep");
    options_.model = "m";
    options_.fallback_model = "constant_velocity";
  }
  ~ReplayStreamTest() override {
    if (server_ != nullptr) server_->Shutdown(std::chrono::system_clock::now());
  }

  void Serve(std::vector<int> break_after, Answers answers = Answers::kTyped) {
    service_ = std::make_unique<ScriptedStreams>(rec_, std::move(break_after), answers);
    grpc::ServerBuilder builder;
    int port = 0;
    builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
    builder.RegisterService(service_.get());
    server_ = builder.BuildAndStart();
    ASSERT_NE(server_, nullptr);
    target_.name = "127.0.0.1:" + std::to_string(port);
    target_.channels = {grpc::CreateChannel(target_.name, grpc::InsecureChannelCredentials())};
    target_.prepare = [](grpc::ClientContext*) {};
  }

  absl::StatusOr<StreamEnd> Replay(ReplayTally* tally, PredictionsWriter* out = nullptr) {
    ReplayProgress progress(stderr, ProgressStyle::kNone, options_.frames.first,
                            options_.frames.size(), options_.rate.speedup());
    return ReplayStream(target_, frames_, options_, &progress, tally, out);
  }

  TrackFile file_;
  const Recording& rec_;
  const FrameIndex frames_;
  StreamReplayOptions options_;
  std::unique_ptr<ScriptedStreams> service_;
  std::unique_ptr<grpc::Server> server_;
  StreamTarget target_;
};

std::vector<int64_t> Range(int64_t first, int64_t last) {
  std::vector<int64_t> v;
  for (int64_t f = first; f <= last; ++f) v.push_back(f);
  return v;
}

TEST_F(ReplayStreamTest, EveryFrameIsSentOnceAndEveryResultTallied) {
  Serve({});
  ReplayTally tally(rec_);
  const absl::StatusOr<StreamEnd> end = Replay(&tally);
  ASSERT_TRUE(end.ok()) << end.status();
  EXPECT_TRUE(end->status.ok()) << end->status.error_message();
  EXPECT_TRUE(end->results_status.ok()) << end->results_status;
  EXPECT_EQ(end->newest_answered, 29);
  const std::vector<SeenStream> seen = service_->seen();
  ASSERT_EQ(seen.size(), 1u);
  EXPECT_EQ(seen[0].config.model(), "m");
  EXPECT_EQ(seen[0].config.fallback_model(), "constant_velocity");
  EXPECT_FALSE(seen[0].config.packed_results());
  EXPECT_FALSE(seen[0].config.packed_incomplete());
  EXPECT_EQ(seen[0].frames, Range(10, 29));
  EXPECT_FALSE(seen[0].packed);
  for (int n : seen[0].vehicles) EXPECT_EQ(n, 12);
  EXPECT_EQ(tally.results(), 20);
  ASSERT_EQ(tally.frames().size(), 20u);
  for (const FrameCounts& f : tally.frames()) EXPECT_EQ(f.model, 12) << f.frame_id;
  EXPECT_EQ(tally.model_rmse().n(), 20 * 12);
  EXPECT_EQ(tally.model_rmse().Row("model"),
            "| model | 240 | 0.0000 | 0.0000 | 0.0000 | 0.0000 | 0.0000 |");
  EXPECT_GT(tally.answer_bytes().predictions, 0);
  EXPECT_TRUE(tally.breaks().empty());
}

// Packed frames out, packed results back, unpacked before the tally and the file see them.
TEST_F(ReplayStreamTest, PackedFramesAndResults) {
  Serve({}, Answers::kPacked);
  options_.packed = true;
  options_.rate = *ReplayRate::Parse("max");
  const std::string dir = testing::MakeTempDir("replay_stream");
  absl::StatusOr<std::unique_ptr<PredictionsWriter>> out =
      PredictionsWriter::Open(dir + "/p.csv", PredictionsFormat::kCsv);
  ASSERT_TRUE(out.ok()) << out.status();
  ReplayTally tally(rec_);
  const absl::StatusOr<StreamEnd> end = Replay(&tally, out->get());
  ASSERT_TRUE(end.ok()) << end.status();
  EXPECT_TRUE(end->status.ok()) << end->status.error_message();
  EXPECT_TRUE(end->results_status.ok()) << end->results_status;
  const std::vector<SeenStream> seen = service_->seen();
  ASSERT_EQ(seen.size(), 1u);
  EXPECT_TRUE(seen[0].config.packed_results());
  EXPECT_TRUE(seen[0].config.packed_incomplete());
  EXPECT_TRUE(seen[0].packed);
  EXPECT_EQ(seen[0].frames, Range(10, 29));
  EXPECT_EQ(tally.results(), 20);
  EXPECT_EQ(tally.model_rmse().n(), 240);
  EXPECT_EQ((*out)->rows(), 240);
  // The futures went through float feet: within a float's precision of the recorded metres.
  EXPECT_THAT(tally.model_rmse().Row("model"), HasSubstr("| model | 240 | 0.000"));
  std::filesystem::remove_all(dir);
}

// Lockstep: stream 1 answers frames 10–14 and ends on reading 15, which is lost; stream 2 goes on
// from 16, and its first result is predicted by the model again.
TEST_F(ReplayStreamTest, AStreamEndingUnavailableIsReopenedFromTheNextFrame) {
  Serve({5});
  ReplayTally tally(rec_);
  const absl::StatusOr<StreamEnd> end = Replay(&tally);
  ASSERT_TRUE(end.ok()) << end.status();
  EXPECT_TRUE(end->status.ok()) << end->status.error_message();
  EXPECT_EQ(end->newest_answered, 29);
  const std::vector<SeenStream> seen = service_->seen();
  ASSERT_EQ(seen.size(), 2u);
  EXPECT_EQ(seen[0].frames, Range(10, 15));
  EXPECT_EQ(seen[1].frames, Range(16, 29));
  ASSERT_EQ(tally.breaks().size(), 1u);
  const StreamBreak& b = tally.breaks()[0];
  EXPECT_EQ(b.after_frame, 14);
  EXPECT_EQ(b.lost, 1);
  EXPECT_EQ(b.why, "UNAVAILABLE: the replica is stopping");
  EXPECT_EQ(b.resumed_at, 16);
  EXPECT_EQ(tally.results(), 5 + 14);
}

// As fast as possible the writer runs ahead of the answers: whatever was sent and not answered
// is lost, and the next stream starts after it.
TEST_F(ReplayStreamTest, AtMaxRateTheFramesLostAreTheSentOnesNotAnswered) {
  Serve({5});
  options_.rate = *ReplayRate::Parse("max");
  ReplayTally tally(rec_);
  const absl::StatusOr<StreamEnd> end = Replay(&tally);
  ASSERT_TRUE(end.ok()) << end.status();
  const std::vector<SeenStream> seen = service_->seen();
  ASSERT_EQ(tally.breaks().size(), 1u);
  const StreamBreak& b = tally.breaks()[0];
  EXPECT_EQ(b.after_frame, 14);
  EXPECT_GE(b.lost, 1);
  EXPECT_EQ(tally.results() + b.lost, 20);
  EXPECT_TRUE(end->status.ok()) << end->status.error_message();
  if (seen.size() == 1) {
    EXPECT_EQ(b.after_frame + b.lost, 29) << "only a stream that sent every frame is not reopened";
  } else {
    ASSERT_EQ(seen.size(), 2u);
    EXPECT_EQ(seen[1].frames.front(), b.after_frame + b.lost + 1);
    EXPECT_EQ(seen[1].frames.back(), 29);
  }
}

TEST_F(ReplayStreamTest, WithoutReconnectsTheBreakEndsTheReplay) {
  Serve({5});
  options_.reconnects = 0;
  ReplayTally tally(rec_);
  const absl::StatusOr<StreamEnd> end = Replay(&tally);
  ASSERT_TRUE(end.ok()) << end.status();
  EXPECT_EQ(end->status.error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_EQ(end->status.error_message(), "the replica is stopping");
  EXPECT_EQ(end->newest_answered, 14);
  EXPECT_TRUE(tally.breaks().empty());
  EXPECT_EQ(service_->seen().size(), 1u);
}

// One reconnect allowed, two breaks: the second ends the replay.
TEST_F(ReplayStreamTest, BreaksBeyondTheReconnectsEndTheReplay) {
  Serve({3, 3});
  options_.reconnects = 1;
  ReplayTally tally(rec_);
  const absl::StatusOr<StreamEnd> end = Replay(&tally);
  ASSERT_TRUE(end.ok()) << end.status();
  EXPECT_EQ(end->status.error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_EQ(end->newest_answered, 16);  // stream 2: frames 14–16 answered, 17 lost
  ASSERT_EQ(tally.breaks().size(), 1u);
  EXPECT_EQ(tally.breaks()[0].after_frame, 12);
  EXPECT_EQ(service_->seen().size(), 2u);
}

// The break came on the last frame: every frame was sent, nothing to go on with.
TEST_F(ReplayStreamTest, ABreakAfterTheLastFrameWasSentEndsTheReplayOk) {
  Serve({19});
  ReplayTally tally(rec_);
  const absl::StatusOr<StreamEnd> end = Replay(&tally);
  ASSERT_TRUE(end.ok()) << end.status();
  EXPECT_TRUE(end->status.ok()) << end->status.error_message();
  EXPECT_EQ(end->newest_answered, 28);
  ASSERT_EQ(tally.breaks().size(), 1u);
  EXPECT_EQ(tally.breaks()[0].lost, 1);
  EXPECT_EQ(service_->seen().size(), 1u);
}

// A stream ending before any result is a wrong target or a server down: not retried.
TEST_F(ReplayStreamTest, AFirstStreamEndingBeforeAnyResultIsNotRetried) {
  Serve({0});
  ReplayTally tally(rec_);
  const absl::StatusOr<StreamEnd> end = Replay(&tally);
  ASSERT_TRUE(end.ok()) << end.status();
  EXPECT_EQ(end->status.error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_EQ(end->newest_answered, 9);
  EXPECT_EQ(tally.results(), 0);
  EXPECT_EQ(service_->seen().size(), 1u);
}

TEST_F(ReplayStreamTest, NoServerIsAnErrorBeforeAnything) {
  Serve({});
  server_->Shutdown(std::chrono::system_clock::now());
  server_.reset();
  ReplayTally tally(rec_);
  const absl::StatusOr<StreamEnd> end = Replay(&tally);
  ASSERT_FALSE(end.ok());
  EXPECT_TRUE(absl::IsUnavailable(end.status())) << end.status();
  EXPECT_THAT(std::string(end.status().message()), ::testing::StartsWith("UNAVAILABLE: "));
  EXPECT_EQ(tally.results(), 0);
}

TEST_F(ReplayStreamTest, AMalformedPackedAnswerStopsTheReplayNamingTheFrame) {
  Serve({}, Answers::kMalformedPacked);
  ReplayTally tally(rec_);
  const absl::StatusOr<StreamEnd> end = Replay(&tally);
  ASSERT_TRUE(end.ok()) << end.status();
  EXPECT_TRUE(absl::IsDataLoss(end->results_status)) << end->results_status;
  EXPECT_THAT(std::string(end->results_status.message()), ::testing::StartsWith("frame 10: "));
  EXPECT_EQ(tally.results(), 0);
  EXPECT_TRUE(tally.breaks().empty());
}

// Predictions the file cannot take are not worth computing: the stream is cancelled.
TEST_F(ReplayStreamTest, APredictionTheFileRefusesStopsTheReplay) {
  Serve({}, Answers::kShortFutures);
  const std::string dir = testing::MakeTempDir("replay_stream_out");
  absl::StatusOr<std::unique_ptr<PredictionsWriter>> out =
      PredictionsWriter::Open(dir + "/p.jsonl", PredictionsFormat::kJsonLines);
  ASSERT_TRUE(out.ok()) << out.status();
  ReplayTally tally(rec_);
  const absl::StatusOr<StreamEnd> end = Replay(&tally, out->get());
  ASSERT_TRUE(end.ok()) << end.status();
  EXPECT_TRUE(absl::IsDataLoss(end->results_status)) << end->results_status;
  EXPECT_THAT(end->results_status.message(),
              HasSubstr("frame 10: vehicle 1: the server sent 9 future points"));
  EXPECT_EQ(end->status.error_code(), grpc::StatusCode::CANCELLED);
  EXPECT_EQ(tally.results(), 1);
  EXPECT_EQ((*out)->rows(), 0);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace trajpred::client
