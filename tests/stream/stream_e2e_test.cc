// SceneStream against the real trajpred-server: the shared US-101 chunk replayed frame by frame
// gives, for every (vehicle, frame), the offline pipeline's piece run through the same model;
// bad streams get errors naming the frame and never hurt the server.
#include <chrono>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "client/replay_frames.h"
#include "gmock/gmock.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "model/dataset/pieces.h"
#include "model/tracks/ngsim_reader.h"
#include "model/weights/model_file.h"
#include "model/weights/safetensors.h"
#include "proto/codec/stream_codec.h"
#include "tests/server/test_models.h"
#include "tests/stream/stream_server_test.h"
#include "trajpred/v1/stream.grpc.pb.h"
#include "util/file_io.h"

namespace trajpred::testing {
namespace {

namespace v1 = trajpred::v1;
using ::testing::HasSubstr;

const char kChunk[] = TRAJPRED_SHARED_DATA_DIR "/ngsim/us101-0750am-0805am-first65535.csv";
constexpr int32_t kLastCompleteFrame = 540;  // the chunk's scene is complete up to here

absl::StatusOr<TrackFile> ReadChunk() {
  absl::StatusOr<std::string> bytes = ReadFileBytes(kChunk);
  if (!bytes.ok()) return bytes.status();
  return ParseNgsim(kChunk, *bytes, {});
}

using StreamE2e = StreamServerTest;

// A small synthetic frame: three lanes of three vehicles at 25 m/s.
v1::SceneFrame Traffic(int64_t frame_id, int64_t time_us) {
  v1::SceneFrame f;
  f.set_frame_id(frame_id);
  f.set_time_us(time_us);
  const double s = 25.0 * static_cast<double>(time_us) / 1e6;
  for (int lane = 1; lane <= 3; ++lane) {
    for (int k = 0; k < 3; ++k) {
      v1::VehicleObservation* v = f.add_vehicles();
      v->set_id(lane * 10 + k);
      v->set_lane(lane);
      v->set_x(3.7 * lane);
      v->set_y(20.0 * k + s);
    }
  }
  return f;
}

TEST_F(StreamE2e, SharedChunkMatchesTheOfflinePiecesThroughTheSameModel) {
  if (!std::filesystem::exists(kChunk))
    GTEST_SKIP() << "the shared NGSIM chunk is absent: " << kChunk;
  absl::StatusOr<TrackFile> file = ReadChunk();
  ASSERT_TRUE(file.ok()) << file.status();
  ASSERT_EQ(file->recordings.size(), 1u);
  const Recording& rec = file->recordings.front();
  const FrameIndex frames(rec);
  // Replayed frames; kept short for the sanitizer builds, long enough for hundreds of pieces.
  int32_t first = INT32_MAX;
  for (const Track& t : rec.tracks) first = std::min(first, t.first_frame);
  const int32_t last = std::min(kLastCompleteFrame, first + 250);

  // The offline pipeline: every vehicle, every frame, all lanes.
  std::vector<Ego> egos;
  for (const Track& t : rec.tracks) egos.push_back(Ego{&t, -1});
  PieceOptions options;
  options.egos = EgoMode::kEveryVehicle;
  options.last_frame = last;
  options.lanes = {1, 2, 3, 4, 5, 6, 7, 8};
  Dataset pieces;
  PieceStats stats;
  ExtractPieces(rec, frames, egos, options, 0, 0, &pieces, &stats, nullptr);
  ASSERT_GT(pieces.size(), 100u) << "too few pieces to compare";
  StartServer();
  absl::StatusOr<LoadedModel> model = LoadModelFile(model_path_);
  ASSERT_TRUE(model.ok()) << model.status();
  std::vector<float> offline(pieces.size() * kFutureFloats);
  ASSERT_TRUE(model->predictor->Predict(pieces.scenes, absl::MakeSpan(offline)).ok());

  // Lockstep, so that no frame is skipped.
  std::map<std::pair<int32_t, int32_t>, v1::VehiclePrediction> served;
  grpc::ClientContext ctx;
  std::unique_ptr<Stream> stream = Open(&ctx, 240);
  for (int32_t f = first; f <= last; ++f) {
    ASSERT_TRUE(Send(*stream, client::NgsimSceneFrame(frames, f))) << f;
    v1::FrameResult r;
    ASSERT_TRUE(stream->Read(&r)) << f;
    ASSERT_FALSE(r.has_error()) << r.error().message();
    ASSERT_EQ(r.frame_id(), f);
    ASSERT_EQ(r.skipped_frames(), 0);
    EXPECT_EQ(r.model().version(), model->version);
    for (const v1::VehiclePrediction& p : r.predictions()) {
      EXPECT_FALSE(p.fallback());
      served[{p.vehicle_id(), f}] = p;
    }
  }
  stream->WritesDone();
  ASSERT_TRUE(stream->Finish().ok());

  int compared = 0;
  for (size_t i = 0; i < pieces.size(); ++i) {
    const PieceInfo& info = pieces.pieces[i];
    auto it = served.find({info.vehicle_id, info.frame});
    ASSERT_NE(it, served.end()) << "the server did not predict vehicle " << info.vehicle_id
                                << " at frame " << info.frame;
    const v1::VehiclePrediction& p = it->second;
    ASSERT_EQ(p.neighbour_ids_size(), kSlots);
    for (int s = 0; s < kSlots; ++s) EXPECT_EQ(p.neighbour_ids(s), info.neighbour_ids[s]) << s;
    const TrackRow& now = rec.row(*rec.FindTrack(info.vehicle_id), info.frame);
    ASSERT_EQ(p.future().points_size(), kFuturePoints);
    for (int k = 0; k < kFuturePoints; ++k) {
      const float* o = offline.data() + i * kFutureFloats;
      const double ox = (now.x + o[FutureIndex(k, 0)]) * kMetresPerFoot;
      const double oy = (now.y + o[FutureIndex(k, 1)]) * kMetresPerFoot;
      ASSERT_NEAR(p.future().points(k).x(), ox, 1e-4) << info.vehicle_id << "@" << info.frame;
      ASSERT_NEAR(p.future().points(k).y(), oy, 1e-4) << info.vehicle_id << "@" << info.frame;
    }
    ++compared;
  }
  EXPECT_EQ(compared, static_cast<int>(pieces.size()));
  RecordProperty("pieces_compared", compared);
}

// StreamConfig.packed_results and packed_incomplete (with the frames sent packed too) answer the
// same frames with the same predictions, neighbours, fallback flags, models and incomplete
// vehicles as the typed form.
TEST_F(StreamE2e, PackedResultsCarryTheTypedAnswers) {
  if (!std::filesystem::exists(kChunk))
    GTEST_SKIP() << "the shared NGSIM chunk is absent: " << kChunk;
  absl::StatusOr<TrackFile> file = ReadChunk();
  ASSERT_TRUE(file.ok()) << file.status();
  const Recording& rec = file->recordings.front();
  const FrameIndex frames(rec);
  int32_t first = INT32_MAX;
  for (const Track& t : rec.tracks) first = std::min(first, t.first_frame);
  const int32_t last = first + 180;  // the road fills up about 130 frames in
  StartServer();

  auto replay = [&](bool packed) {
    std::vector<v1::FrameResult> results;
    grpc::ClientContext ctx;
    std::unique_ptr<Stream> stream = Open(&ctx, 120);
    v1::StreamRequest config;
    config.mutable_config()->set_fallback_model("constant_velocity");
    config.mutable_config()->set_packed_results(packed);
    config.mutable_config()->set_packed_incomplete(packed);
    EXPECT_TRUE(stream->Write(config));
    for (int32_t f = first; f <= last; ++f) {
      EXPECT_TRUE(Send(*stream, client::NgsimSceneFrame(frames, f, packed))) << f;
      v1::FrameResult r;
      EXPECT_TRUE(stream->Read(&r)) << f;
      EXPECT_EQ(r.has_packed_predictions(), packed) << f;
      EXPECT_EQ(r.has_packed_incomplete(), packed) << f;
      EXPECT_EQ(r.predictions_size() == 0 || !packed, true) << f;
      EXPECT_EQ(r.incomplete_size() == 0 || !packed, true) << f;
      if (packed && r.packed_incomplete().count() > 20) {
        EXPECT_LT(r.packed_incomplete().reasons_size(), r.packed_incomplete().count()) << f;
      }
      absl::Status s = api::UnpackFrameResult(&r);
      EXPECT_TRUE(s.ok()) << s;
      results.push_back(std::move(r));
    }
    stream->WritesDone();
    EXPECT_TRUE(stream->Finish().ok());
    return results;
  };
  const std::vector<v1::FrameResult> typed = replay(false);
  const std::vector<v1::FrameResult> packed = replay(true);
  ASSERT_EQ(packed.size(), typed.size());
  int model_rows = 0, fallback_rows = 0, incomplete_rows = 0;
  for (size_t k = 0; k < typed.size(); ++k) {
    const v1::FrameResult& a = typed[k];
    const v1::FrameResult& b = packed[k];
    ASSERT_EQ(b.frame_id(), a.frame_id());
    ASSERT_EQ(b.incomplete_size(), a.incomplete_size()) << a.frame_id();
    for (int i = 0; i < a.incomplete_size(); ++i) {
      const v1::IncompleteVehicle& ia = a.incomplete(i);
      const v1::IncompleteVehicle& ib = b.incomplete(i);
      ASSERT_EQ(ib.vehicle_id(), ia.vehicle_id());
      ASSERT_EQ(ib.reason(), ia.reason());
      ASSERT_EQ(ib.neighbour_ids_size(), kSlots);
      for (int s = 0; s < kSlots; ++s) ASSERT_EQ(ib.neighbour_ids(s), ia.neighbour_ids(s));
      ++incomplete_rows;
    }
    ASSERT_EQ(b.predictions_size(), a.predictions_size()) << a.frame_id();
    for (int i = 0; i < a.predictions_size(); ++i) {
      const v1::VehiclePrediction& pa = a.predictions(i);
      const v1::VehiclePrediction& pb = b.predictions(i);
      ASSERT_EQ(pb.vehicle_id(), pa.vehicle_id());
      ASSERT_EQ(pb.fallback(), pa.fallback());
      ASSERT_EQ(pb.model().version(), pa.model().version());
      ASSERT_EQ(pb.model().name(), pa.model().name());
      ASSERT_EQ(pb.neighbour_ids_size(), kSlots);
      for (int s = 0; s < kSlots; ++s) ASSERT_EQ(pb.neighbour_ids(s), pa.neighbour_ids(s));
      ASSERT_EQ(pb.future().points_size(), kFuturePoints);
      for (int t = 0; t < kFuturePoints; ++t) {
        // The same floats decoded to the same doubles; only batch composition could differ.
        ASSERT_NEAR(pb.future().points(t).x(), pa.future().points(t).x(), 1e-6);
        ASSERT_NEAR(pb.future().points(t).y(), pa.future().points(t).y(), 1e-6);
      }
      ++(pa.fallback() ? fallback_rows : model_rows);
    }
  }
  EXPECT_GT(model_rows, 100);
  EXPECT_GT(fallback_rows, 100);
  EXPECT_GT(incomplete_rows, 100);

  v1::FrameResult broken = packed.back();
  broken.mutable_packed_predictions()->set_count(3);
  broken.mutable_packed_predictions()->set_vehicle_ids(std::string(8, '\0'));
  const absl::Status s = api::UnpackFrameResult(&broken);
  EXPECT_THAT(s.message(), HasSubstr("packed_predictions.vehicle_ids holds 8 bytes; count 3"));
}

TEST_F(StreamE2e, BadFramesAreRefusedNamingTheFrameAndTheStreamGoesOn) {
  StartServer({"--stream_max_vehicles", "50"});
  grpc::ClientContext ctx;
  std::unique_ptr<Stream> stream = Open(&ctx);
  auto roundtrip = [&](const v1::SceneFrame& f) {
    EXPECT_TRUE(Send(*stream, f));
    v1::FrameResult r;
    EXPECT_TRUE(stream->Read(&r));
    return r;
  };
  EXPECT_FALSE(roundtrip(Traffic(1, 1'000'000)).has_error());
  v1::FrameResult back = roundtrip(Traffic(2, 900'000));
  EXPECT_EQ(back.error().code(), static_cast<int>(grpc::StatusCode::INVALID_ARGUMENT));
  EXPECT_THAT(back.error().message(), HasSubstr("frame 2: time_us 900000 is before"));
  EXPECT_THAT(roundtrip(Traffic(3, 1'000'000)).error().message(),
              HasSubstr("frame 3: time_us 1000000 repeats"));
  v1::SceneFrame dup = Traffic(4, 1'100'000);
  dup.mutable_vehicles(1)->set_id(dup.vehicles(0).id());
  EXPECT_THAT(roundtrip(dup).error().message(),
              HasSubstr("frame 4: vehicle id 10 appears more than once"));
  v1::SceneFrame nan = Traffic(5, 1'100'000);
  nan.mutable_vehicles(7)->set_x(std::nan(""));
  EXPECT_THAT(roundtrip(nan).error().message(),
              HasSubstr("frame 5: vehicles[7] (id 31): x is NaN"));
  v1::SceneFrame many = Traffic(6, 1'100'000);
  for (int i = 0; i < 100000; ++i) {
    v1::VehicleObservation* v = many.add_vehicles();
    v->set_id(1000 + i);
    v->set_lane(1);
    v->set_y(i);
  }
  EXPECT_THAT(roundtrip(many).error().message(),
              HasSubstr("frame 6: 100009 vehicles is more than this server's limit of 50"));
  // The refused frames left the tracks alone: the next good frame is predicted as usual.
  v1::FrameResult good = roundtrip(Traffic(7, 1'100'000));
  EXPECT_FALSE(good.has_error()) << good.error().message();
  EXPECT_EQ(good.frame_id(), 7);
  EXPECT_EQ(good.incomplete_size(), 9);  // 0.1 s of history so far
  EXPECT_THAT(good.incomplete(4).reason(), HasSubstr("of the 3 s history"));
  stream->WritesDone();
  EXPECT_TRUE(stream->Finish().ok());
}

// The frame with its vehicles in the packed form.
v1::SceneFrame Packed(v1::SceneFrame f) {
  for (const v1::VehicleObservation& v : f.vehicles()) {
    api::AppendPackedVehicle({v.id(), v.lane(), v.x(), v.y()}, f.mutable_packed_vehicles());
  }
  f.clear_vehicles();
  return f;
}

// Packed frames: refused with the typed form's messages, their own mistakes named, and
// predicted to the last bit as the typed frames are.
TEST_F(StreamE2e, PackedFramesAreCheckedAndPredictedAsTypedOnes) {
  StartServer({"--stream_max_vehicles", "50"});
  grpc::ClientContext ctx;
  std::unique_ptr<Stream> stream = Open(&ctx);
  auto roundtrip = [&](Stream& s, const v1::SceneFrame& f) {
    EXPECT_TRUE(Send(s, f));
    v1::FrameResult r;
    EXPECT_TRUE(s.Read(&r));
    return r;
  };
  EXPECT_FALSE(roundtrip(*stream, Packed(Traffic(1, 1'000'000))).has_error());
  v1::SceneFrame dup = Traffic(4, 1'100'000);
  dup.mutable_vehicles(1)->set_id(dup.vehicles(0).id());
  EXPECT_THAT(roundtrip(*stream, Packed(dup)).error().message(),
              HasSubstr("frame 4: vehicle id 10 appears more than once"));
  v1::SceneFrame nan = Traffic(5, 1'100'000);
  nan.mutable_vehicles(7)->set_x(std::nan(""));
  v1::FrameResult refused = roundtrip(*stream, Packed(nan));
  EXPECT_EQ(refused.error().code(), static_cast<int>(grpc::StatusCode::INVALID_ARGUMENT));
  EXPECT_THAT(refused.error().message(), HasSubstr("frame 5: vehicles[7] (id 31): x is NaN"));
  v1::SceneFrame bad_lane = Traffic(6, 1'100'000);
  bad_lane.mutable_vehicles(2)->set_lane(-1);
  EXPECT_THAT(roundtrip(*stream, Packed(bad_lane)).error().message(),
              HasSubstr("frame 6: vehicles[2] (id 12): lane must be >= 0"));
  v1::SceneFrame short_xy = Packed(Traffic(7, 1'100'000));
  short_xy.mutable_packed_vehicles()->mutable_xy()->pop_back();
  EXPECT_THAT(roundtrip(*stream, short_xy).error().message(),
              HasSubstr("frame 7: packed_vehicles: id_lane has 72 bytes and xy 143, but count 9 "
                        "needs 72"));
  v1::SceneFrame miscounted = Packed(Traffic(8, 1'100'000));
  miscounted.mutable_packed_vehicles()->set_count(60);
  EXPECT_THAT(roundtrip(*stream, miscounted).error().message(),
              HasSubstr("frame 8: packed_vehicles: id_lane has 72 bytes and xy 144, but count 60"));
  v1::SceneFrame both = Packed(Traffic(9, 1'100'000));
  *both.add_vehicles() = Traffic(9, 1'100'000).vehicles(0);
  EXPECT_THAT(roundtrip(*stream, both).error().message(),
              HasSubstr("frame 9: set vehicles or packed_vehicles, not both"));
  v1::SceneFrame many;
  many.set_frame_id(10);
  many.set_time_us(1'100'000);
  for (int i = 0; i < 60; ++i)
    api::AppendPackedVehicle({1000 + i, 1, 0, 1.0 * i}, many.mutable_packed_vehicles());
  EXPECT_THAT(roundtrip(*stream, many).error().message(),
              HasSubstr("frame 10: 60 vehicles is more than this server's limit of 50"));
  stream->WritesDone();
  EXPECT_TRUE(stream->Finish().ok());

  // 3.1 s of frames, typed on one stream and packed on another: the same results.
  grpc::ClientContext typed_ctx, packed_ctx;
  std::unique_ptr<Stream> typed = Open(&typed_ctx);
  std::unique_ptr<Stream> packed = Open(&packed_ctx);
  int predicted = 0;
  for (int k = 0; k < 32; ++k) {
    const v1::SceneFrame f = Traffic(k + 1, 1'000'000 + 100'000 * k);
    const v1::FrameResult want = roundtrip(*typed, f);
    const v1::FrameResult got = roundtrip(*packed, Packed(f));
    EXPECT_EQ(got.SerializeAsString(), want.SerializeAsString()) << "frame " << k + 1;
    predicted += want.predictions_size();
  }
  EXPECT_GT(predicted, 0);
  typed->WritesDone();
  packed->WritesDone();
  EXPECT_TRUE(typed->Finish().ok());
  EXPECT_TRUE(packed->Finish().ok());
}

TEST_F(StreamE2e, FullHistoryPredictsTheMiddleVehicleAndFallbackAnswersTheRest) {
  StartServer();
  grpc::ClientContext ctx;
  std::unique_ptr<Stream> stream = Open(&ctx);
  v1::StreamRequest config;
  config.mutable_config()->set_fallback_model("constant_velocity");
  ASSERT_TRUE(stream->Write(config));
  v1::FrameResult r;
  for (int i = 0; i <= 30; ++i) {  // 3 s at 10 Hz
    ASSERT_TRUE(Send(*stream, Traffic(i, 5'000'000 + i * 100'000)));
    ASSERT_TRUE(stream->Read(&r));
    ASSERT_FALSE(r.has_error()) << r.error().message();
  }
  ASSERT_EQ(r.predictions_size(), 9);
  for (const v1::VehiclePrediction& p : r.predictions()) {
    ASSERT_EQ(p.future().points_size(), kFuturePoints);
    if (p.vehicle_id() == 21) {
      EXPECT_FALSE(p.fallback());
      EXPECT_EQ(p.model().architecture(), "cnn_lstm");
      EXPECT_THAT(p.neighbour_ids(), ::testing::ElementsAre(10, 11, 12, 20, 21, 22, 30, 31, 32));
    } else {
      EXPECT_TRUE(p.fallback()) << p.vehicle_id();
      EXPECT_EQ(p.model().name(), "constant_velocity");
      // 25 m/s held for 5 s, straight ahead.
      EXPECT_NEAR(p.future().points(9).y() - (20.0 * (p.vehicle_id() % 10) + 25.0 * 8.0), 125.0,
                  1e-3);
    }
  }
  EXPECT_EQ(r.incomplete_size(), 8);
  stream->WritesDone();
  EXPECT_TRUE(stream->Finish().ok());

  // A fallback that needs the neighbours is refused.
  grpc::ClientContext ctx2;
  std::unique_ptr<Stream> bad = Open(&ctx2);
  config.mutable_config()->set_fallback_model("cnn_lstm");
  ASSERT_TRUE(bad->Write(config));
  bad->WritesDone();
  grpc::Status s = bad->Finish();
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), HasSubstr("needs the neighbours"));
}

// The last result of a stream of `model` (packed answers when `packed`, unpacked here) fed 3 s
// of `frame_at` at 10 Hz.
v1::FrameResult LastResult(v1::SceneStream::Stub& stub, const std::string& model, bool packed,
                           v1::SceneFrame (*frame_at)(int64_t, int64_t)) {
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  std::unique_ptr<Stream> stream = stub.StreamScene(&ctx);
  v1::StreamRequest config;
  config.mutable_config()->set_model(model);
  config.mutable_config()->set_packed_results(packed);
  config.mutable_config()->set_packed_incomplete(packed);
  EXPECT_TRUE(stream->Write(config));
  v1::FrameResult r;
  for (int i = 0; i <= 30; ++i) {
    v1::StreamRequest request;
    *request.mutable_frame() = frame_at(i, 5'000'000 + i * 100'000);
    EXPECT_TRUE(stream->Write(request));
    EXPECT_TRUE(stream->Read(&r));
    EXPECT_FALSE(r.has_error()) << r.error().message();
  }
  stream->WritesDone();
  EXPECT_TRUE(stream->Finish().ok());
  EXPECT_TRUE(api::UnpackFrameResult(&r).ok());
  return r;
}

// One vehicle alone on the road, at 25 m/s in lane 2.
v1::SceneFrame Alone(int64_t frame_id, int64_t time_us) {
  v1::SceneFrame f;
  f.set_frame_id(frame_id);
  f.set_time_us(time_us);
  v1::VehicleObservation* v = f.add_vehicles();
  v->set_id(7);
  v->set_lane(2);
  v->set_x(5.5);
  v->set_y(25.0 * static_cast<double>(time_us) / 1e6);
  return f;
}

// Each model is asked only for the slots it reads: a vehicle alone gets vanilla_lstm's answer
// and that of a cnn_lstm trained with empty slots, and is incomplete to one trained on complete
// scenes; in the 3×3 traffic the trained model answers all nine, naming the empty slots. Typed
// and packed results agree.
TEST_F(StreamE2e, EveryVehicleWithItsHistoryGetsTheAnswerOfAModelThatNeedsNoMoreSlots) {
  dir_ = MakeTempDir("stream_slots");
  const std::string cnn = dir_ + "/cnn.safetensors", vanilla = dir_ + "/vanilla.safetensors",
                    trained = dir_ + "/trained.safetensors";
  WriteFile(cnn, ModelBytes(Architecture::kCnnLstm, 7));
  WriteFile(vanilla, ModelBytes(Architecture::kVanillaLstm, 7));
  WriteFile(trained, SerializeModel(InitParams(Architecture::kCnnLstm, 7),
                                    {{kEmptySlotsKey, kEmptySlotsTrained}}));
  server_ = std::make_unique<ServerProcess>(std::vector<std::string>{
      "--model", "cnn_lstm=" + cnn + ",vanilla_lstm=" + vanilla + ",trained=" + trained,
      "--workers", "2"});
  stub_ = v1::SceneStream::NewStub(server_->Channel());
  for (const bool packed : {false, true}) {
    SCOPED_TRACE(packed ? "packed" : "typed");
    const v1::FrameResult cnn_alone = LastResult(*stub_, "cnn_lstm", packed, Alone);
    EXPECT_EQ(cnn_alone.predictions_size(), 0);
    ASSERT_EQ(cnn_alone.incomplete_size(), 1);
    EXPECT_THAT(cnn_alone.incomplete(0).reason(), HasSubstr("slots 1 (left-lane following)"));
    for (const char* model : {"vanilla_lstm", "trained"}) {
      const v1::FrameResult r = LastResult(*stub_, model, packed, Alone);
      EXPECT_EQ(r.incomplete_size(), 0) << model;
      ASSERT_EQ(r.predictions_size(), 1) << model;
      const v1::VehiclePrediction& p = r.predictions(0);
      EXPECT_EQ(p.vehicle_id(), 7);
      EXPECT_FALSE(p.fallback());
      EXPECT_EQ(p.model().name(), model);
      EXPECT_EQ(p.slot_mask(), 0x010u) << model;
      EXPECT_THAT(p.neighbour_ids(), ::testing::ElementsAre(-1, -1, -1, -1, 7, -1, -1, -1, -1));
      ASSERT_EQ(p.future().points_size(), kFuturePoints);
    }
    const v1::FrameResult traffic = LastResult(*stub_, "trained", packed, Traffic);
    EXPECT_EQ(traffic.incomplete_size(), 0);
    ASSERT_EQ(traffic.predictions_size(), 9);
    for (const v1::VehiclePrediction& p : traffic.predictions()) {
      // Every neighbour found has its history, so the empty slots are those the search left.
      uint32_t found = 0;
      for (int s = 0; s < kSlots; ++s) found |= p.neighbour_ids(s) != -1 ? 1u << s : 0u;
      EXPECT_EQ(p.slot_mask(), found) << p.vehicle_id();
      // The middle of lane 1 lacks slots 1-3 (no left lane), that of lane 3 slots 7-9.
      const uint32_t middle[] = {0x1F8u, 0x1FFu, 0x03Fu};  // vehicles 11, 21, 31
      if (p.vehicle_id() % 10 == 1) {
        EXPECT_EQ(p.slot_mask(), middle[p.vehicle_id() / 10 - 1]) << p.vehicle_id();
      }
    }
    const v1::FrameResult complete = LastResult(*stub_, "cnn_lstm", packed, Traffic);
    ASSERT_EQ(complete.predictions_size(), 1);
    EXPECT_EQ(complete.predictions(0).slot_mask(), 0x1FFu);
    EXPECT_EQ(complete.incomplete_size(), 8);
  }
}

TEST_F(StreamE2e, AnUnknownLongModelNameIsNotFoundQuotedShort) {
  StartServer();
  const std::string name(10'000, 'x');
  for (const bool fallback : {false, true}) {
    grpc::ClientContext ctx;
    std::unique_ptr<Stream> stream = Open(&ctx);
    v1::StreamRequest config;
    if (fallback) {
      config.mutable_config()->set_fallback_model(name);
    } else {
      config.mutable_config()->set_model(name);
    }
    ASSERT_TRUE(stream->Write(config));
    stream->WritesDone();
    const grpc::Status s = stream->Finish();
    // A 10,000-byte name echoed whole made a trailer over the client's metadata limit, which
    // gRPC reports as RESOURCE_EXHAUSTED.
    EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND) << fallback << ": " << s.error_message();
    EXPECT_THAT(s.error_message(),
                HasSubstr(absl::StrCat(fallback ? "config.fallback_model" : "config.model",
                                       ": no model named '", std::string(64, 'x'),
                                       "\u2026(10000 bytes)'")));
    EXPECT_LE(s.error_message().size(), 1024u);
  }
}

// A client that sees its stream end and opens the next one at once, at --stream_max_streams,
// is admitted: the slot is free before the final status is sent.
TEST_F(StreamE2e, AStreamsSlotIsFreeWhenItsClientSeesTheEnd) {
  StartServer({"--stream_max_streams", "1"});
  for (int i = 0; i < 300; ++i) {
    grpc::ClientContext ctx;
    std::unique_ptr<Stream> stream = Open(&ctx, 10);
    ASSERT_TRUE(Send(*stream, Traffic(0, 100'000)));
    v1::FrameResult r;
    ASSERT_TRUE(stream->Read(&r)) << "stream " << i << " was refused";
    stream->WritesDone();
    const grpc::Status s = stream->Finish();
    ASSERT_TRUE(s.ok()) << "stream " << i << ": " << s.error_message();
  }
}

TEST_F(StreamE2e, DisconnectingClientsFreeTheirStreamSlots) {
  StartServer({"--stream_max_streams", "2"});
  struct Open {
    std::unique_ptr<grpc::ClientContext> ctx;
    std::unique_ptr<Stream> stream;
  };
  // A stream that got a result; slots of cancelled streams are freed asynchronously, so a
  // refused attempt is retried (bounded).
  auto accepted = [&]() -> Open {
    for (int attempt = 0; attempt < 100; ++attempt) {
      Open o{std::make_unique<grpc::ClientContext>(), nullptr};
      o.stream = this->Open(o.ctx.get(), 10);
      v1::FrameResult r;
      if (Send(*o.stream, Traffic(0, 100'000)) && o.stream->Read(&r)) return o;
      o.stream->Finish();
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    ADD_FAILURE() << "no stream slot came free";
    return {};
  };
  for (int round = 0; round < 3; ++round) {
    Open a = accepted();
    Open b = accepted();
    ASSERT_TRUE(a.stream && b.stream) << "round " << round;
    for (int i = 1; i < 5; ++i) {
      ASSERT_TRUE(Send(*a.stream, Traffic(i, (i + 1) * 100'000)));
      ASSERT_TRUE(Send(*b.stream, Traffic(i, (i + 1) * 100'000)));
    }
    // A third stream is over the limit.
    grpc::ClientContext c;
    std::unique_ptr<Stream> sc = this->Open(&c);
    v1::FrameResult r;
    EXPECT_FALSE(sc->Read(&r));
    grpc::Status s = sc->Finish();
    EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
    EXPECT_THAT(s.error_message(), HasSubstr("--stream_max_streams"));
    // Both clients vanish mid-stream, without WritesDone; the next round needs their slots.
    a.ctx->TryCancel();
    b.ctx->TryCancel();
    a.stream->Finish();
    b.stream->Finish();
  }
}

TEST_F(StreamE2e, AFrameAtTheEndOfTimeIsRefusedAndNeverWedgesTheServer) {
  StartServer({"--stream_max_streams", "16", "--grace_period", "1s"});
  v1::SceneFrame hostile = Traffic(1, 0);
  hostile.set_time_us(std::numeric_limits<int64_t>::min());
  // More such streams than there are slots, one after the other: each is answered and frees its
  // slot.
  for (int i = 0; i < 17; ++i) {
    grpc::ClientContext ctx;
    std::unique_ptr<Stream> stream = Open(&ctx, 10);
    ASSERT_TRUE(Send(*stream, hostile)) << i;
    v1::FrameResult r;
    ASSERT_TRUE(stream->Read(&r)) << "stream " << i << " got no answer";
    EXPECT_EQ(r.error().code(), static_cast<int>(grpc::StatusCode::INVALID_ARGUMENT));
    EXPECT_THAT(r.error().message(), HasSubstr("frame 1: time_us -9223372036854775808 is beyond"));
    stream->WritesDone();
    ASSERT_TRUE(stream->Finish().ok()) << i;
  }
  // A stream that got one goes on with sane frames, and is still open when the drain starts.
  grpc::ClientContext ctx;
  std::unique_ptr<Stream> stream = Open(&ctx, 30);
  v1::FrameResult r;
  ASSERT_TRUE(Send(*stream, hostile));
  ASSERT_TRUE(stream->Read(&r));
  EXPECT_TRUE(r.has_error());
  ASSERT_TRUE(Send(*stream, Traffic(2, 1'000'000)));
  ASSERT_TRUE(stream->Read(&r));
  EXPECT_FALSE(r.has_error()) << r.error().message();
  EXPECT_EQ(r.frame_id(), 2);
  EXPECT_EQ(r.tracked_vehicles(), 9);
  server_->Signal(SIGTERM);
  EXPECT_EQ(server_->Wait(20), 0) << server_->Log();
}

TEST_F(StreamE2e, AHotReloadAppliesBetweenFramesAndEachResultNamesItsVersion) {
  StartServer({"--reload_interval", "0"});
  grpc::ClientContext ctx;
  std::unique_ptr<Stream> stream = Open(&ctx);
  const std::string old_version =
      LoadModelFromBytes(ModelBytes(Architecture::kCnnLstm, 7))->version;
  const std::string new_bytes = ModelBytes(Architecture::kCnnLstm, 8);
  const std::string new_version = LoadModelFromBytes(new_bytes)->version;
  std::vector<std::string> versions;
  std::vector<double> ego_future_y;
  bool reloaded = false;
  for (int i = 0; i < 400 && (versions.empty() || versions.back() != new_version); ++i) {
    ASSERT_TRUE(Send(*stream, Traffic(i, 5'000'000 + i * 100'000)));
    v1::FrameResult r;
    ASSERT_TRUE(stream->Read(&r));
    ASSERT_FALSE(r.has_error()) << r.error().message();
    versions.push_back(r.model().version());
    for (const v1::VehiclePrediction& p : r.predictions()) {
      EXPECT_EQ(p.model().version(), r.model().version()) << "one version per frame";
    }
    if (i == 40 && !reloaded) {  // full histories by now: replace the weights mid-stream
      ASSERT_EQ(r.predictions_size(), 1);
      WriteFile(model_path_, new_bytes);
      server_->Signal(SIGHUP);
      reloaded = true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(i > 40 ? 20 : 0));
  }
  ASSERT_EQ(versions.back(), new_version) << "the reload never reached the stream";
  // Old weights up to some frame, the new ones from the next frame on: never mixed, never back.
  size_t switch_at = 0;
  while (switch_at < versions.size() && versions[switch_at] == old_version) ++switch_at;
  EXPECT_GT(switch_at, 40u);
  for (size_t i = switch_at; i < versions.size(); ++i) EXPECT_EQ(versions[i], new_version) << i;
  stream->WritesDone();
  EXPECT_TRUE(stream->Finish().ok());
}

TEST_F(StreamE2e, AClientThatNeverReadsGetsFramesSkippedNotQueued) {
  if (!std::filesystem::exists(kChunk))
    GTEST_SKIP() << "the shared NGSIM chunk is absent: " << kChunk;
  absl::StatusOr<std::string> bytes = ReadFileBytes(kChunk);
  ASSERT_TRUE(bytes.ok());
  absl::StatusOr<TrackFile> file = ParseNgsim(kChunk, *bytes, {});
  ASSERT_TRUE(file.ok());
  const FrameIndex frames(file->recordings.front());
  StartServer({"--workers", "1"});
  grpc::ClientContext ctx;
  std::unique_ptr<Stream> stream = Open(&ctx, 120);
  // Every frame sent without reading anything back.
  int sent = 0;
  for (int32_t f = 100; f <= kLastCompleteFrame; ++f, ++sent) {
    ASSERT_TRUE(Send(*stream, client::NgsimSceneFrame(frames, f))) << f;
  }
  stream->WritesDone();
  int64_t results = 0;
  int64_t skipped = 0;
  int64_t last = 0;
  v1::FrameResult r;
  while (stream->Read(&r)) {
    ASSERT_FALSE(r.has_error()) << r.error().message();
    ++results;
    skipped += r.skipped_frames();
    EXPECT_LE(r.skipped_frame_ids_size(), 64);
    EXPECT_GT(r.frame_id(), last);
    last = r.frame_id();
  }
  ASSERT_TRUE(stream->Finish().ok());
  // Every frame is accounted for, exactly once: predicted, or reported as skipped.
  EXPECT_EQ(results + skipped, sent);
  // The newest frame is always predicted in the end.
  EXPECT_EQ(last, kLastCompleteFrame);
  RecordProperty("results", static_cast<int>(results));
  RecordProperty("skipped", static_cast<int>(skipped));
}

}  // namespace
}  // namespace trajpred::testing
