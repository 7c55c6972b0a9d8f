// The SceneStream codec in-process: frames decoded from the typed and the packed form alike
// (and refused alike), a frame's answers built into typed and packed results, and packed
// results unpacked back into the typed ones.
#include "proto/codec/stream_codec.h"

#include <bit>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "model/core/scene_layout.h"
#include "proto/codec/scene_codec.h"

namespace trajpred::api {
namespace {

using server::StreamBatch;
using server::StreamFrameIn;
using server::StreamVehicleScene;
using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::IsEmpty;

// Nine vehicles with awkward values: far from the origin, negative, sub-millimetre.
v1::SceneFrame TypedFrame() {
  v1::SceneFrame f;
  f.set_frame_id(42);
  f.set_time_us(-1'234'567);
  for (int i = 0; i < 9; ++i) {
    v1::VehicleObservation* v = f.add_vehicles();
    v->set_id(i == 4 ? std::numeric_limits<int32_t>::max() : 100 - 7 * i);
    v->set_lane(i % 4);
    v->set_x(6.5e6 + 0.1 * i + 1e-9);
    v->set_y(-3.25e5 - 17.0 / (i + 1));
  }
  return f;
}

v1::SceneFrame PackedFrame(const v1::SceneFrame& typed) {
  v1::SceneFrame f;
  f.set_frame_id(typed.frame_id());
  f.set_time_us(typed.time_us());
  for (const v1::VehicleObservation& v : typed.vehicles()) {
    AppendPackedVehicle({v.id(), v.lane(), v.x(), v.y()}, f.mutable_packed_vehicles());
  }
  return f;
}

TEST(StreamCodecTest, ATypedFrameDecodesToItsObservationsInOrder) {
  const v1::SceneFrame f = TypedFrame();
  StreamFrameIn in;
  in.vehicles.push_back({1, 1, 1, 1});  // overwritten
  ASSERT_TRUE(DecodeFrame(f, 9, &in).ok());
  EXPECT_EQ(in.frame_id, 42);
  EXPECT_EQ(in.time_us, -1'234'567);
  ASSERT_EQ(in.vehicles.size(), 9u);
  for (int i = 0; i < 9; ++i) {
    EXPECT_EQ(in.vehicles[i].id, f.vehicles(i).id());
    EXPECT_EQ(in.vehicles[i].lane, f.vehicles(i).lane());
    EXPECT_EQ(in.vehicles[i].x, f.vehicles(i).x());
    EXPECT_EQ(in.vehicles[i].y, f.vehicles(i).y());
  }
}

TEST(StreamCodecTest, APackedFrameDecodesToTheTypedFramesObservationsToTheBit) {
  const v1::SceneFrame typed = TypedFrame();
  const v1::SceneFrame packed = PackedFrame(typed);
  ASSERT_EQ(packed.packed_vehicles().count(), 9);
  EXPECT_EQ(packed.vehicles_size(), 0);
  StreamFrameIn a, b;
  ASSERT_TRUE(DecodeFrame(typed, 9, &a).ok());
  ASSERT_TRUE(DecodeFrame(packed, 9, &b).ok());
  EXPECT_EQ(b.frame_id, a.frame_id);
  EXPECT_EQ(b.time_us, a.time_us);
  ASSERT_EQ(b.vehicles.size(), a.vehicles.size());
  for (size_t i = 0; i < a.vehicles.size(); ++i) {
    EXPECT_EQ(b.vehicles[i].id, a.vehicles[i].id);
    EXPECT_EQ(b.vehicles[i].lane, a.vehicles[i].lane);
    EXPECT_EQ(std::bit_cast<uint64_t>(b.vehicles[i].x), std::bit_cast<uint64_t>(a.vehicles[i].x));
    EXPECT_EQ(std::bit_cast<uint64_t>(b.vehicles[i].y), std::bit_cast<uint64_t>(a.vehicles[i].y));
  }
  // A NaN travels as it is: the tracks, not the codec, refuse it.
  v1::SceneFrame nan = typed;
  nan.mutable_vehicles(3)->set_x(std::nan(""));
  ASSERT_TRUE(DecodeFrame(PackedFrame(nan), 9, &b).ok());
  EXPECT_TRUE(std::isnan(b.vehicles[3].x));
}

TEST(StreamCodecTest, PackedVehiclesAreLittleEndianRowsThatReadBack) {
  v1::PackedVehicles packed;
  AppendPackedVehicle({-3, 7, 1.5, -2.25}, &packed);
  AppendPackedVehicle({0x01020304, 0, 6.5e6, 1e-300}, &packed);
  ASSERT_TRUE(CheckPackedVehicles(packed, "packed_vehicles").ok());
  EXPECT_EQ(packed.count(), 2);
  ASSERT_EQ(packed.id_lane().size(), 16u);
  ASSERT_EQ(packed.xy().size(), 32u);
  // Row 1's id, least significant byte first.
  EXPECT_EQ(packed.id_lane().substr(8, 4), std::string("\x04\x03\x02\x01", 4));
  uint64_t bits = 0;
  for (int i = 7; i >= 0; --i) bits = (bits << 8) | static_cast<unsigned char>(packed.xy()[i]);
  EXPECT_EQ(std::bit_cast<double>(bits), 1.5);
  const PackedVehicle first = PackedVehicleAt(packed, 0);
  EXPECT_EQ(first.id, -3);
  EXPECT_EQ(first.lane, 7);
  EXPECT_EQ(first.x, 1.5);
  EXPECT_EQ(first.y, -2.25);
  const PackedVehicle second = PackedVehicleAt(packed, 1);
  EXPECT_EQ(second.id, 0x01020304);
  EXPECT_EQ(second.lane, 0);
  EXPECT_EQ(second.x, 6.5e6);
  EXPECT_EQ(second.y, 1e-300);
}

TEST(StreamCodecTest, AFrameOfTheWrongFormOrSizeIsRefusedNamingItBeforeACopy) {
  StreamFrameIn in;
  auto refusal = [&](const v1::SceneFrame& f, int max_vehicles) {
    const absl::Status s = DecodeFrame(f, max_vehicles, &in);
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(in.vehicles, IsEmpty());
    return std::string(s.message());
  };
  const v1::SceneFrame typed = TypedFrame();
  EXPECT_THAT(refusal(typed, 8),
              HasSubstr("frame 42: 9 vehicles is more than this server's limit of 8 per frame "
                        "(--stream_max_vehicles)"));
  EXPECT_THAT(refusal(PackedFrame(typed), 8),
              HasSubstr("frame 42: 9 vehicles is more than this server's limit of 8"));
  v1::SceneFrame both = PackedFrame(typed);
  *both.add_vehicles() = typed.vehicles(0);
  EXPECT_EQ(refusal(both, 100), "frame 42: set vehicles or packed_vehicles, not both");
  v1::SceneFrame short_xy = PackedFrame(typed);
  short_xy.mutable_packed_vehicles()->mutable_xy()->pop_back();
  EXPECT_THAT(refusal(short_xy, 100),
              HasSubstr("frame 42: packed_vehicles: id_lane has 72 bytes and xy 143, but count 9 "
                        "needs 72 ([9, 2] little-endian int32) and 144 ([9, 2] little-endian "
                        "float64)"));
  v1::SceneFrame miscounted = PackedFrame(typed);
  miscounted.mutable_packed_vehicles()->set_count(60);
  EXPECT_THAT(
      refusal(miscounted, 100),
      HasSubstr("frame 42: packed_vehicles: id_lane has 72 bytes and xy 144, but count 60"));
  v1::SceneFrame negative = PackedFrame(typed);
  negative.mutable_packed_vehicles()->set_count(-1);
  EXPECT_THAT(refusal(negative, 100),
              HasSubstr("frame 42: packed_vehicles: count is -1, negative"));
  // An empty packed form is a frame without vehicles, as an empty typed one is.
  v1::SceneFrame empty;
  empty.mutable_packed_vehicles();
  EXPECT_TRUE(DecodeFrame(empty, 100, &in).ok());
  EXPECT_THAT(in.vehicles, IsEmpty());
}

// A scene (ego-centred feet) whose ego drives `speed` m/s straight on; the neighbours zero.
std::vector<float> EgoScene(double speed) {
  std::vector<float> scene(kSceneFloats, 0.0f);
  for (int t = 0; t < kHistoryPoints; ++t) {
    const double ago = (kHistoryPoints - 1 - t) * kHistoryStepSeconds;
    scene[SceneIndex(kEgoSlot, t, 1)] = static_cast<float>(-speed * ago / kMetresPerFoot);
  }
  return scene;
}

// Four vehicles in id order: 5 and 11 complete, 7 incomplete with its ego history (the
// fallback's), 9 incomplete without one. The model's scenes drive 23 m/s (5) and 14 m/s (11),
// the fallback's 30 m/s (7).
StreamBatch Batch() {
  StreamBatch b;
  b.frame_id = 3;
  b.time_us = 600'000;
  auto vehicle = [](int32_t id, bool complete, bool ego_history, const char* reason, double x,
                    double y) {
    StreamVehicleScene v;
    v.vehicle_id = id;
    for (int s = 0; s < kSlots; ++s) v.neighbour_ids[s] = s == kEgoSlot ? id : id * 100 + s;
    if (!complete) v.neighbour_ids[0] = kNoVehicle;
    v.model_scene = complete;
    v.slot_mask = complete ? kAllSlots : 0;
    v.ego_history = ego_history;
    v.reason = reason;
    v.origin_x = x;
    v.origin_y = y;
    return v;
  };
  b.vehicles = {vehicle(5, true, true, "", 1e6, 2.5),
                vehicle(7, false, true, "slot 1 (left-lane preceding) is empty", -40.0, 3e5),
                vehicle(9, false, false, "the ego has 1.2 s of the 3 s history", 0.5, 0.25),
                vehicle(11, true, true, "", 17.0, -8.0)};
  // 11 answered with its left lane empty, as a model trained with empty slots answers.
  for (int s = 0; s < 3; ++s) b.vehicles[3].neighbour_ids[s] = kNoVehicle;
  b.vehicles[3].slot_mask = 0x1F8;
  b.scene_of = {0, 3};
  b.masks = {kAllSlots, 0x1F8};
  b.ego_scene_of = {1};
  for (double speed : {23.0, 14.0}) {
    const std::vector<float> scene = EgoScene(speed);
    b.scenes.insert(b.scenes.end(), scene.begin(), scene.end());
  }
  b.ego_scenes = EgoScene(30.0);
  return b;
}

std::vector<float> Futures(int n, float base) {
  std::vector<float> f(static_cast<size_t>(n) * kFutureFloats);
  for (size_t i = 0; i < f.size(); ++i) f[i] = base + 0.37f * static_cast<float>(i);
  return f;
}

v1::ModelRef Ref(const char* name, const char* architecture) {
  v1::ModelRef ref;
  ref.set_name(name);
  ref.set_version(std::string(name) + "-sha");
  ref.set_architecture(architecture);
  return ref;
}

// Speeds 9–19 m/s, the rest unbounded.
TrainedRange SpeedRange() {
  TrainedRange range;
  range.low = {9.0, -1e9, -1e9};
  range.high = {19.0, 1e9, 1e9};
  return range;
}

// The result as the stream builds it: the model in its header, then the answers.
v1::FrameResult Build(ResultForm form, bool with_fallback, bool with_ranges = false,
                      RangeCounts* counts = nullptr) {
  static const StreamBatch batch = Batch();
  static const std::vector<float> futures = Futures(2, 1.0f);
  static const std::vector<float> fallback_futures = Futures(1, -5.0f);
  static const v1::ModelRef model = Ref("cnn", "cnn_lstm");
  static const v1::ModelRef fallback = Ref("constant_velocity", "constant_velocity");
  v1::FrameResult r;
  r.set_frame_id(batch.frame_id);
  *r.mutable_model() = model;
  static const TrainedRange range = SpeedRange();
  FrameAnswers answers{&batch, futures, &model, {}, nullptr};
  if (with_fallback) {
    answers.fallback_futures = fallback_futures;
    answers.fallback_model = &fallback;
  }
  if (with_ranges) {
    answers.range = &range;
    answers.fallback_range = &range;
  }
  const RangeCounts c = AddFrameAnswers(answers, form, &r);
  if (counts != nullptr) *counts = c;
  return r;
}

TEST(StreamCodecTest, TypedAnswersListEveryVehicleInIdOrder) {
  const StreamBatch batch = Batch();
  const std::vector<float> futures = Futures(2, 1.0f);
  const std::vector<float> fallback_futures = Futures(1, -5.0f);
  const v1::FrameResult r = Build({}, /*with_fallback=*/true);
  EXPECT_FALSE(r.has_packed_predictions());
  EXPECT_FALSE(r.has_packed_incomplete());
  ASSERT_EQ(r.predictions_size(), 3);
  const v1::VehiclePrediction& p5 = r.predictions(0);
  const v1::VehiclePrediction& p7 = r.predictions(1);
  const v1::VehiclePrediction& p11 = r.predictions(2);
  EXPECT_EQ(p5.vehicle_id(), 5);
  EXPECT_EQ(p7.vehicle_id(), 7);
  EXPECT_EQ(p11.vehicle_id(), 11);
  EXPECT_FALSE(p5.fallback());
  EXPECT_TRUE(p7.fallback());
  EXPECT_FALSE(p11.fallback());
  EXPECT_EQ(p5.model().name(), "cnn");
  EXPECT_EQ(p5.model().version(), "cnn-sha");
  EXPECT_EQ(p5.model().architecture(), "cnn_lstm");
  EXPECT_EQ(p7.model().name(), "constant_velocity");
  EXPECT_EQ(p7.model().architecture(), "constant_velocity");
  EXPECT_EQ(p11.model().name(), "cnn");
  EXPECT_THAT(p5.neighbour_ids(), ElementsAre(500, 501, 502, 503, 5, 505, 506, 507, 508));
  EXPECT_THAT(p7.neighbour_ids(), ElementsAre(-1, 701, 702, 703, 7, 705, 706, 707, 708));
  EXPECT_THAT(p11.neighbour_ids(), ElementsAre(-1, -1, -1, 1103, 11, 1105, 1106, 1107, 1108));
  // The slots each answer read: all, the ego alone (a fallback), all but the left lane.
  EXPECT_EQ(p5.slot_mask(), 0x1FFu);
  EXPECT_EQ(p7.slot_mask(), 0x010u);
  EXPECT_EQ(p11.slot_mask(), 0x1F8u);
  // Each future is its own row, decoded from its vehicle's origin.
  v1::Trajectory want;
  DecodeFuture(futures.data(), {1e6, 2.5}, &want);
  EXPECT_EQ(p5.future().SerializeAsString(), want.SerializeAsString());
  DecodeFuture(futures.data() + kFutureFloats, {17.0, -8.0}, &want);
  EXPECT_EQ(p11.future().SerializeAsString(), want.SerializeAsString());
  DecodeFuture(fallback_futures.data(), {-40.0, 3e5}, &want);
  EXPECT_EQ(p7.future().SerializeAsString(), want.SerializeAsString());

  ASSERT_EQ(r.incomplete_size(), 2);
  EXPECT_EQ(r.incomplete(0).vehicle_id(), 7);
  EXPECT_EQ(r.incomplete(0).reason(), "slot 1 (left-lane preceding) is empty");
  EXPECT_THAT(r.incomplete(0).neighbour_ids(),
              ElementsAre(-1, 701, 702, 703, 7, 705, 706, 707, 708));
  EXPECT_EQ(r.incomplete(1).vehicle_id(), 9);
  EXPECT_EQ(r.incomplete(1).reason(), "the ego has 1.2 s of the 3 s history");

  // Without a fallback the incomplete vehicles are only listed.
  const v1::FrameResult bare = Build({}, /*with_fallback=*/false);
  ASSERT_EQ(bare.predictions_size(), 2);
  EXPECT_EQ(bare.predictions(0).vehicle_id(), 5);
  EXPECT_EQ(bare.predictions(1).vehicle_id(), 11);
  EXPECT_EQ(bare.incomplete_size(), 2);
}

TEST(StreamCodecTest, PackedAnswersUnpackToTheTypedResultInEveryForm) {
  for (bool with_fallback : {true, false}) {
    const std::string typed = Build({}, with_fallback).SerializeAsString();
    for (const ResultForm form :
         {ResultForm{true, true}, ResultForm{true, false}, ResultForm{false, true}}) {
      v1::FrameResult r = Build(form, with_fallback);
      EXPECT_EQ(r.has_packed_predictions(), form.packed_predictions);
      EXPECT_EQ(r.has_packed_incomplete(), form.packed_incomplete);
      if (form.packed_predictions) {
        EXPECT_EQ(r.predictions_size(), 0);
        EXPECT_EQ(r.packed_predictions().count(), with_fallback ? 3 : 2);
        EXPECT_EQ(r.packed_predictions().fallback(),
                  with_fallback ? std::string("\0\1\0", 3) : std::string("\0\0", 2));
        EXPECT_EQ(r.packed_predictions().has_fallback_model(), with_fallback);
        EXPECT_EQ(r.packed_predictions().futures().size(),
                  static_cast<size_t>(r.packed_predictions().count()) * kPackedFutureBytes);
        // Little-endian uint32 rows.
        EXPECT_EQ(r.packed_predictions().slot_masks(),
                  with_fallback ? std::string("\xff\1\0\0\x10\0\0\0\xf8\1\0\0", 12)
                                : std::string("\xff\1\0\0\xf8\1\0\0", 8));
      }
      if (form.packed_incomplete) {
        EXPECT_EQ(r.incomplete_size(), 0);
        EXPECT_EQ(r.packed_incomplete().count(), 2);
      }
      ASSERT_TRUE(UnpackFrameResult(&r).ok());
      EXPECT_EQ(r.SerializeAsString(), typed)
          << "fallback " << with_fallback << ", packed " << form.packed_predictions << "/"
          << form.packed_incomplete;
    }
  }
}

TEST(StreamCodecTest, AnswersOutsideTheirModelsTrainedRangeAreFlaggedInEveryForm) {
  // Without ranges nothing is flagged, in either form.
  RangeCounts counts;
  v1::FrameResult plain = Build({}, /*with_fallback=*/true, /*with_ranges=*/false, &counts);
  EXPECT_EQ(counts.model + counts.fallback, 0);
  for (const v1::VehiclePrediction& p : plain.predictions()) {
    EXPECT_FALSE(p.outside_trained_range()) << p.vehicle_id();
    EXPECT_EQ(p.range_excess_size(), 0);
  }
  EXPECT_EQ(Build({true, true}, true).packed_predictions().outside_trained_range(),
            std::string(3, '\0'));

  // 5 (23 m/s, the model's) and 7 (30 m/s, the fallback's) are outside 9–19 m/s, 11 is not.
  const v1::FrameResult typed = Build({}, true, /*with_ranges=*/true, &counts);
  EXPECT_EQ(counts.model, 1);
  EXPECT_EQ(counts.fallback, 1);
  ASSERT_EQ(typed.predictions_size(), 3);
  const v1::VehiclePrediction& p5 = typed.predictions(0);
  EXPECT_TRUE(p5.outside_trained_range());
  ASSERT_EQ(p5.range_excess_size(), 1);
  EXPECT_EQ(p5.range_excess(0).quantity(), "ego_speed_mps");
  EXPECT_NEAR(p5.range_excess(0).value(), 23.0, 1e-4);
  EXPECT_EQ(p5.range_excess(0).trained_low(), 9.0);
  EXPECT_EQ(p5.range_excess(0).trained_high(), 19.0);
  EXPECT_TRUE(typed.predictions(1).outside_trained_range());
  EXPECT_NEAR(typed.predictions(1).range_excess(0).value(), 30.0, 1e-4);
  EXPECT_FALSE(typed.predictions(2).outside_trained_range());
  EXPECT_EQ(typed.predictions(2).range_excess_size(), 0);

  // Packed: one byte of range flags a row; unpacked, the flag and the quantity, without values.
  v1::FrameResult packed = Build({true, true}, true, /*with_ranges=*/true, &counts);
  EXPECT_EQ(counts.model, 1);
  EXPECT_EQ(packed.packed_predictions().outside_trained_range(), std::string("\1\1\0", 3));
  ASSERT_TRUE(UnpackFrameResult(&packed).ok());
  ASSERT_EQ(packed.predictions_size(), 3);
  for (int i = 0; i < 3; ++i) {
    const v1::VehiclePrediction& p = packed.predictions(i);
    EXPECT_EQ(p.outside_trained_range(), typed.predictions(i).outside_trained_range());
    ASSERT_EQ(p.range_excess_size(), typed.predictions(i).range_excess_size());
    for (const v1::RangeExcess& e : p.range_excess()) {
      EXPECT_EQ(e.quantity(), "ego_speed_mps");
      EXPECT_TRUE(std::isnan(e.value()));
      EXPECT_TRUE(std::isnan(e.trained_low()));
    }
  }
  // A result from a server older than the flags (no array) unpacks with nothing flagged.
  v1::FrameResult old = Build({true, true}, true, /*with_ranges=*/true);
  old.mutable_packed_predictions()->clear_outside_trained_range();
  ASSERT_TRUE(UnpackFrameResult(&old).ok());
  for (const v1::VehiclePrediction& p : old.predictions()) EXPECT_FALSE(p.outside_trained_range());
}

TEST(StreamCodecTest, UnpackingATypedResultLeavesItAsItIs) {
  v1::FrameResult r = Build({}, /*with_fallback=*/true);
  const std::string before = r.SerializeAsString();
  ASSERT_TRUE(UnpackFrameResult(&r).ok());
  EXPECT_EQ(r.SerializeAsString(), before);
}

// The INVALID_ARGUMENT message UnpackFrameResult gives for `broken`.
std::string RefusalOf(v1::FrameResult broken) {
  const absl::Status s = UnpackFrameResult(&broken);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  return std::string(s.message());
}

TEST(StreamCodecTest, MalformedPackedPredictionsAreNamed) {
  const v1::FrameResult good = Build({true, true}, /*with_fallback=*/true);
  struct Damage {
    std::function<void(v1::PackedPredictions*)> apply;
    std::string message;
  };
  const Damage damages[] = {
      {[](v1::PackedPredictions* p) { p->set_count(4); },
       "packed_predictions.vehicle_ids holds 12 bytes; count 4 needs 16"},
      {[](v1::PackedPredictions* p) { p->mutable_futures()->pop_back(); },
       "packed_predictions.futures holds 479 bytes; count 3 needs 480"},
      {[](v1::PackedPredictions* p) { p->mutable_neighbour_ids()->clear(); },
       "packed_predictions.neighbour_ids holds 0 bytes; count 3 needs 108"},
      {[](v1::PackedPredictions* p) { p->mutable_fallback()->push_back(0); },
       "packed_predictions.fallback holds 4 bytes; count 3 needs 3"},
      {[](v1::PackedPredictions* p) { p->mutable_slot_masks()->resize(8); },
       "packed_predictions.slot_masks holds 8 bytes; count 3 needs 12"},
      {[](v1::PackedPredictions* p) { p->mutable_outside_trained_range()->resize(2); },
       "packed_predictions.outside_trained_range holds 2 bytes; count 3 needs 3"},
      {[](v1::PackedPredictions* p) { p->set_count(-2); }, "packed_predictions.count is -2"},
  };
  for (const Damage& damage : damages) {
    v1::FrameResult broken = good;
    damage.apply(broken.mutable_packed_predictions());
    EXPECT_THAT(RefusalOf(std::move(broken)), HasSubstr(damage.message));
  }
}

TEST(StreamCodecTest, ClearingTheAnswersLeavesTheHeaderInEveryForm) {
  v1::FrameResult header;
  header.set_frame_id(Batch().frame_id);
  *header.mutable_model() = Ref("cnn", "cnn_lstm");
  for (bool with_fallback : {true, false}) {
    for (const ResultForm form : {ResultForm{false, false}, ResultForm{true, true},
                                  ResultForm{true, false}, ResultForm{false, true}}) {
      v1::FrameResult r = Build(form, with_fallback);
      ClearFrameAnswers(&r);
      EXPECT_EQ(r.SerializeAsString(), header.SerializeAsString())
          << "fallback " << with_fallback << ", packed " << form.packed_predictions << "/"
          << form.packed_incomplete;
    }
  }
}

// The largest packed result of a frame whose vehicles are all predicted: every varint of the
// header at its longest, 64 skipped ids, long model names and both ModelRefs set.
TEST(StreamCodecTest, PackedFrameResultBytesBoundsAFullyPredictedFrame) {
  constexpr int64_t kMin = std::numeric_limits<int64_t>::min();
  for (const size_t name_bytes : {size_t{1}, size_t{17}, size_t{300}}) {
    for (const int n : {0, 1, 300, 100'000}) {
      StreamBatch batch;
      batch.vehicles.resize(n);
      for (int i = 0; i < n; ++i) {
        batch.vehicles[i].vehicle_id = std::numeric_limits<int32_t>::max() - i;
        batch.vehicles[i].neighbour_ids.fill(kNoVehicle);
        batch.vehicles[i].model_scene = true;
        batch.vehicles[i].slot_mask = kAllSlots;
        batch.scene_of.push_back(i);
      }
      const std::vector<float> futures = Futures(n, 3.0f);
      v1::ModelRef model;
      model.set_name(std::string(name_bytes, 'm'));
      model.set_version(std::string(64, 'f'));      // a SHA-256 in hex
      model.set_architecture("constant_velocity");  // the longest architecture name
      v1::FrameResult r;
      r.set_frame_id(kMin);
      r.set_time_us(kMin);
      r.set_skipped_frames(kMin);
      for (int k = 0; k < 64; ++k) r.add_skipped_frame_ids(kMin);
      r.set_tracked_vehicles(std::numeric_limits<int32_t>::max());
      *r.mutable_model() = model;
      AddFrameAnswers(FrameAnswers{&batch, futures, &model, {}, nullptr}, {true, true}, &r);
      *r.mutable_packed_predictions()->mutable_fallback_model() = model;
      const int64_t bytes = static_cast<int64_t>(r.ByteSizeLong());
      const int64_t bound = PackedFrameResultBytes(n, name_bytes);
      EXPECT_LE(bytes, bound) << n << " vehicles, names of " << name_bytes;
      EXPECT_GT(bytes, bound - 200) << n << " vehicles, names of " << name_bytes;
    }
  }
}

TEST(StreamCodecTest, AFrameErrorCarriesTheStatusAsItIs) {
  v1::FrameResult r;
  r.set_frame_id(8);
  SetFrameError(absl::ResourceExhaustedError("frame 8: the queue is full"), &r);
  EXPECT_EQ(r.error().code(), static_cast<int>(absl::StatusCode::kResourceExhausted));
  EXPECT_EQ(r.error().message(), "frame 8: the queue is full");
  EXPECT_EQ(r.frame_id(), 8);
}

TEST(StreamCodecTest, PackedIncompleteStoresEachReasonOnceAndUnpacksToTheTypedList) {
  v1::FrameResult result;
  PackedIncompleteWriter writer(result.mutable_packed_incomplete());
  const std::string reasons[] = {"slot 1 (left-lane preceding) is empty", "slots 4, 6 are empty",
                                 "slot 1 (left-lane preceding) is empty", "slots 4, 6 are empty",
                                 "slot 2 (preceding) vehicle 9: x is NaN"};
  for (int i = 0; i < 5; ++i) {
    int32_t neighbours[kSlots];
    for (int s = 0; s < kSlots; ++s) neighbours[s] = s == i ? -1 : 100 * i + s;
    writer.Append(10 + i, neighbours, std::string(reasons[i]));  // a temporary text
  }
  const v1::PackedIncomplete& packed = result.packed_incomplete();
  EXPECT_EQ(packed.count(), 5);
  EXPECT_EQ(packed.reasons_size(), 3);
  EXPECT_EQ(packed.vehicle_ids().size(), 5 * sizeof(int32_t));
  EXPECT_EQ(packed.neighbour_ids().size(), 5 * kSlots * sizeof(int32_t));
  int32_t third_index;
  std::memcpy(&third_index, packed.reason_index().data() + 2 * sizeof(int32_t), sizeof(int32_t));
  EXPECT_EQ(third_index, 0);

  ASSERT_TRUE(UnpackFrameResult(&result).ok());
  EXPECT_FALSE(result.has_packed_incomplete());
  ASSERT_EQ(result.incomplete_size(), 5);
  for (int i = 0; i < 5; ++i) {
    const v1::IncompleteVehicle& v = result.incomplete(i);
    EXPECT_EQ(v.vehicle_id(), 10 + i);
    EXPECT_EQ(v.reason(), reasons[i]);
    ASSERT_EQ(v.neighbour_ids_size(), kSlots);
    for (int s = 0; s < kSlots; ++s) EXPECT_EQ(v.neighbour_ids(s), s == i ? -1 : 100 * i + s);
  }
}

TEST(StreamCodecTest, MalformedPackedIncompleteIsNamed) {
  v1::FrameResult good;
  PackedIncompleteWriter writer(good.mutable_packed_incomplete());
  const int32_t neighbours[kSlots] = {1, 2, 3, 4, 5, 6, 7, 8, 9};
  writer.Append(1, neighbours, "slot 3 (left-lane following) is empty");
  writer.Append(2, neighbours, "slot 3 (left-lane following) is empty");

  auto message_of = [&](const std::function<void(v1::PackedIncomplete*)>& damage) {
    v1::FrameResult broken = good;
    damage(broken.mutable_packed_incomplete());
    return RefusalOf(std::move(broken));
  };
  EXPECT_THAT(message_of([](v1::PackedIncomplete* p) { p->set_count(3); }),
              HasSubstr("packed_incomplete.vehicle_ids holds 8 bytes; count 3 needs 12"));
  EXPECT_THAT(message_of([](v1::PackedIncomplete* p) { p->mutable_neighbour_ids()->pop_back(); }),
              HasSubstr("packed_incomplete.neighbour_ids holds 71 bytes; count 2 needs 72"));
  EXPECT_THAT(message_of([](v1::PackedIncomplete* p) { p->mutable_reason_index()->clear(); }),
              HasSubstr("packed_incomplete.reason_index holds 0 bytes; count 2 needs 8"));
  EXPECT_THAT(message_of([](v1::PackedIncomplete* p) { (*p->mutable_reason_index())[4] = 1; }),
              HasSubstr("packed_incomplete.reason_index[1] is 1; reasons holds 1"));
  EXPECT_THAT(message_of([](v1::PackedIncomplete* p) { p->set_count(-1); }),
              HasSubstr("packed_incomplete.count is -1"));
}

}  // namespace
}  // namespace trajpred::api
