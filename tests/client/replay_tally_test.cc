#include "client/replay_tally.h"

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "proto/codec/stream_codec.h"
#include "tests/client/replay_traffic.h"

namespace trajpred::client {
namespace {

namespace v1 = trajpred::v1;
using ::testing::AllOf;
using ::testing::ElementsAre;
using ::testing::Field;
using ::testing::Pair;

// Three lanes of four vehicles (ids 1–12) over frames 0–199.
class ReplayTallyTest : public ::testing::Test {
 protected:
  ReplayTallyTest() : file_(testing::StraightRoad(3, 4, 199)), rec_(file_.recordings.at(0)) {}

  v1::FrameResult Answer(int64_t frame) const {
    v1::FrameResult r;
    r.set_frame_id(frame);
    r.mutable_model()->set_name("m");
    r.mutable_model()->set_architecture("cnn_lstm");
    r.mutable_model()->set_version("0123456789abcdef");
    return r;
  }
  void AddModel(v1::FrameResult* r, int32_t vehicle, double dx = 0) const {
    *r->add_predictions() = testing::RecordedFuture(rec_, vehicle, r->frame_id(), dx);
  }
  void AddFallback(v1::FrameResult* r, int32_t vehicle, double dx) const {
    v1::VehiclePrediction* p = r->add_predictions();
    *p = testing::RecordedFuture(rec_, vehicle, r->frame_id(), dx);
    p->set_fallback(true);
  }

  TrackFile file_;
  const Recording& rec_;
};

TEST_F(ReplayTallyTest, CountsEveryResultAndEachAnsweredFrame) {
  ReplayTally tally(rec_);
  v1::FrameResult first = Answer(40);
  AddModel(&first, 2);
  AddModel(&first, 6);
  AddFallback(&first, 7, 1.0);
  first.add_incomplete()->set_vehicle_id(1);
  first.add_incomplete()->set_vehicle_id(5);
  first.add_incomplete()->set_vehicle_id(9);
  tally.Add(first, {});
  v1::FrameResult error;
  error.set_frame_id(41);
  error.mutable_error()->set_message("frame 41: vehicle 3: x is NaN");
  tally.Add(error, {});
  v1::FrameResult late_error = error;
  late_error.set_frame_id(42);
  late_error.mutable_error()->set_message("frame 42: another");
  tally.Add(late_error, {});
  v1::FrameResult skipping = Answer(45);
  skipping.set_skipped_frames(2);
  AddModel(&skipping, 3);
  tally.Add(skipping, {});

  EXPECT_EQ(tally.results(), 4);
  EXPECT_EQ(tally.errors(), 2);
  EXPECT_EQ(tally.skipped(), 2);
  EXPECT_EQ(tally.first_error(), "frame 41: vehicle 3: x is NaN");
  EXPECT_THAT(tally.models(), ElementsAre(Pair("m cnn_lstm 0123456789ab", 2)));
  EXPECT_THAT(
      tally.frames(),
      ElementsAre(AllOf(Field(&FrameCounts::frame_id, 40), Field(&FrameCounts::model, 2),
                        Field(&FrameCounts::fallback, 1), Field(&FrameCounts::incomplete, 3)),
                  AllOf(Field(&FrameCounts::frame_id, 45), Field(&FrameCounts::model, 1),
                        Field(&FrameCounts::fallback, 0), Field(&FrameCounts::incomplete, 0))));
  EXPECT_EQ(tally.fallback(), 1);
  EXPECT_TRUE(tally.breaks().empty());
}

// Coverage counts the recording's vehicles at each answered frame, by their lane then: the
// model's and the fallback's answers against them; an answer for a vehicle the frame does not
// carry, and a refused frame, count nowhere.
TEST_F(ReplayTallyTest, CoverageCountsEveryVehicleOfTheAnsweredFramesByLane) {
  ReplayTally tally(rec_);
  v1::FrameResult first = Answer(40);
  AddModel(&first, 2);  // lane 1
  AddModel(&first, 6);  // lane 2
  AddFallback(&first, 7, 1.0);
  first.add_incomplete()->set_vehicle_id(1);
  first.add_incomplete()->set_vehicle_id(7);
  first.add_predictions()->set_vehicle_id(99);  // not in the recording
  tally.Add(first, {});
  v1::FrameResult error;
  error.set_frame_id(41);
  error.mutable_error()->set_message("frame 41: vehicle 3: x is NaN");
  tally.Add(error, {});
  v1::FrameResult second = Answer(45);
  AddModel(&second, 3);  // lane 1
  tally.Add(second, {});
  v1::FrameResult past_the_end = Answer(250);
  past_the_end.add_predictions()->set_vehicle_id(3);
  tally.Add(past_the_end, {});

  auto coverage = [](int64_t vehicles, int64_t model, int64_t fallback) {
    return AllOf(Field(&LaneCoverage::vehicles, vehicles), Field(&LaneCoverage::model, model),
                 Field(&LaneCoverage::fallback, fallback));
  };
  EXPECT_THAT(tally.lanes(), ElementsAre(Pair(1, coverage(8, 2, 0)), Pair(2, coverage(8, 1, 1)),
                                         Pair(3, coverage(8, 0, 0))));
  EXPECT_THAT(tally.coverage(), coverage(24, 3, 1));
  // The per-frame counts still count every answer, as the server sent it.
  ASSERT_EQ(tally.frames().size(), 3u);
  EXPECT_EQ(tally.frames()[0].model, 3);
}

// The model's predictions are the recorded future, the fallback's 1 m to the side of it; a
// prediction whose 5 s future is past the recording is not scored.
TEST_F(ReplayTallyTest, ScoresModelAndFallbackApartAgainstTheRecordedFuture) {
  ReplayTally tally(rec_);
  v1::FrameResult r = Answer(100);
  AddModel(&r, 2);
  AddModel(&r, 6);
  AddFallback(&r, 7, 1.0);
  tally.Add(r, {});
  v1::FrameResult end = Answer(150);  // 5 s later is frame 200, not recorded
  v1::VehiclePrediction* p = end.add_predictions();
  *p = testing::RecordedFuture(rec_, 2, 149);
  tally.Add(end, {});

  EXPECT_EQ(tally.model_rmse().n(), 2);
  EXPECT_EQ(tally.model_rmse().Row("model"),
            "| model | 2 | 0.0000 | 0.0000 | 0.0000 | 0.0000 | 0.0000 |");
  EXPECT_EQ(tally.fallback_rmse().Row("fallback"),
            "| fallback | 1 | 1.0000 | 1.0000 | 1.0000 | 1.0000 | 1.0000 |");
  ASSERT_EQ(tally.frames().size(), 2u);
  EXPECT_EQ(tally.frames()[1].model, 1);  // counted, though not scored
}

// After a break, the first frame the model predicts again is when predictions resumed;
// fallback answers alone do not count.
TEST_F(ReplayTallyTest, ABreakRecordsWhenTheModelPredictedAgain) {
  ReplayTally tally(rec_);
  v1::FrameResult before = Answer(40);
  AddModel(&before, 2);
  tally.Add(before, {});
  tally.AddBreak(40, 3, "UNAVAILABLE: the server is shutting down");
  v1::FrameResult fallback_only = Answer(44);
  AddFallback(&fallback_only, 2, 0);
  tally.Add(fallback_only, {});
  ASSERT_EQ(tally.breaks().size(), 1u);
  EXPECT_EQ(tally.breaks()[0].resumed_at, -1);
  v1::FrameResult resumed = Answer(75);
  AddModel(&resumed, 2);
  tally.Add(resumed, {});
  v1::FrameResult later = Answer(76);
  AddModel(&later, 2);
  tally.Add(later, {});
  tally.AddBreak(76, 0, "UNAVAILABLE: gone");

  ASSERT_EQ(tally.breaks().size(), 2u);
  EXPECT_EQ(tally.breaks()[0].after_frame, 40);
  EXPECT_EQ(tally.breaks()[0].lost, 3);
  EXPECT_EQ(tally.breaks()[0].why, "UNAVAILABLE: the server is shutting down");
  EXPECT_EQ(tally.breaks()[0].resumed_at, 75);
  EXPECT_EQ(tally.breaks()[1].resumed_at, -1);
}

TEST_F(ReplayTallyTest, SumsTheAnswerBytesGiven) {
  ReplayTally tally(rec_);
  tally.Add(Answer(40), {100, 60, 30});
  tally.Add(Answer(41), {50, 20, 10});
  EXPECT_EQ(tally.answer_bytes().total, 150);
  EXPECT_EQ(tally.answer_bytes().predictions, 80);
  EXPECT_EQ(tally.answer_bytes().incomplete, 40);
}

// The parts are the fields' whole encodings: a result holding nothing else is their sum.
TEST_F(ReplayTallyTest, AnswerBytesSplitTheEncodingIntoItsParts) {
  v1::FrameResult typed;
  *typed.add_predictions() = testing::RecordedFuture(rec_, 2, 40);
  *typed.add_predictions() = testing::RecordedFuture(rec_, 6, 40);
  typed.add_incomplete()->set_reason("slot 3 (left-lane preceding) is empty");
  AnswerBytes b = AnswerBytesOf(typed);
  EXPECT_GT(b.predictions, 0);
  EXPECT_GT(b.incomplete, 0);
  EXPECT_EQ(b.total, b.predictions + b.incomplete);
  EXPECT_EQ(b.total, static_cast<int64_t>(typed.SerializeAsString().size()));

  v1::FrameResult packed;
  const std::vector<float> future(kFutureFloats, 1.0f);
  const int32_t neighbours[kSlots] = {-1, -1, -1, -1, 2, -1, -1, -1, -1};
  api::AppendPackedPrediction(2, future.data(), {10, 20}, neighbours, false, kAllSlots, 0,
                              packed.mutable_packed_predictions());
  api::PackedIncompleteWriter(packed.mutable_packed_incomplete())
      .Append(5, neighbours, "slot 3 (left-lane preceding) is empty");
  b = AnswerBytesOf(packed);
  EXPECT_GT(b.predictions, 0);
  EXPECT_GT(b.incomplete, 0);
  EXPECT_EQ(b.total, b.predictions + b.incomplete);

  packed.set_frame_id(40);
  packed.set_tracked_vehicles(12);
  const AnswerBytes more = AnswerBytesOf(packed);
  EXPECT_EQ(more.predictions, b.predictions);
  EXPECT_GT(more.total, b.total);
}

}  // namespace
}  // namespace trajpred::client
