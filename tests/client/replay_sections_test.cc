// The corridor's cut (SectionPlan: who owns a position, what a section's stream carries) and the
// halo check (HaloCheck: the owned vehicles whose nine vehicles, or their last 3.5 s, left the
// section's span), on hand-placed traffic.
#include "client/replay_sections.h"

#include <cmath>
#include <limits>
#include <vector>

#include "gtest/gtest.h"
#include "model/tracks/frame_index.h"
#include "tests/client/replay_traffic.h"

namespace trajpred::client {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

TEST(SectionPlanTest, EachPositionHasOneOwnerAndSpansReachTheHaloBeyond) {
  const SectionPlan plan(2, 0, 100, 10);
  EXPECT_EQ(plan.Owner(0), 0);
  EXPECT_EQ(plan.Owner(49.999), 0);
  EXPECT_EQ(plan.Owner(50), 1);
  EXPECT_EQ(plan.Owner(100), 1);
  // Beyond the corridor: the end sections, as their spans reach.
  EXPECT_EQ(plan.Owner(-5), 0);
  EXPECT_EQ(plan.Owner(250), 1);
  EXPECT_EQ(plan.Owner(std::nan("")), 0);
  EXPECT_EQ(plan.OwnedLo(1), 50);
  EXPECT_EQ(plan.OwnedHi(1), 100);
  EXPECT_EQ(plan.SpanFrom(0), -kInf);
  EXPECT_EQ(plan.SpanTo(0), 60);
  EXPECT_EQ(plan.SpanFrom(1), 40);
  EXPECT_EQ(plan.SpanTo(1), kInf);
  EXPECT_TRUE(plan.InSpan(0, 60));
  EXPECT_FALSE(plan.InSpan(0, 60.001));
  EXPECT_TRUE(plan.InSpan(1, 40));
  EXPECT_FALSE(plan.InSpan(1, 39.999));
  // Three sections: the middle one's span is bounded on both sides.
  const SectionPlan three(3, 0, 300, 20);
  EXPECT_EQ(three.Owner(150), 1);
  EXPECT_EQ(three.SpanFrom(1), 80);
  EXPECT_EQ(three.SpanTo(1), 220);
  // One section is the whole corridor.
  const SectionPlan one(1, 0, 300, 0);
  EXPECT_EQ(one.Owner(299), 0);
  EXPECT_TRUE(one.InSpan(0, -1e9));
}

TEST(SectionPlanTest, TheCorridorIsTheReplayedFramesExtentInMetres) {
  // Lanes 1-2 of 3 vehicles 50 ft apart at 4 ft/frame: at frame 10 they span 40-140 ft, at 20
  // 80-180 ft.
  const TrackFile file = testing::StraightRoad(2, 3, 30);
  const FrameIndex frames(file.recordings.at(0));
  absl::StatusOr<SectionPlan> plan = SectionPlan::ForFrames(frames, {10, 20}, 2, 5);
  ASSERT_TRUE(plan.ok()) << plan.status();
  const double y10 = frames.at(10)[0].y, y20 = frames.at(20)[0].y;
  double lo = 1e9, hi = -1e9;
  for (int32_t f : {10, 20}) {
    for (const VehicleState& v : frames.at(f)) {
      lo = std::min(lo, v.y * kMetresPerFoot);
      hi = std::max(hi, v.y * kMetresPerFoot);
    }
  }
  EXPECT_LT(y10, y20);
  EXPECT_EQ(plan->lo(), lo);
  EXPECT_EQ(plan->hi(), hi);
  EXPECT_EQ(plan->sections(), 2);
  EXPECT_EQ(plan->halo(), 5);
  EXPECT_FALSE(SectionPlan::ForFrames(frames, {100, 120}, 2, 5).ok());
}

VehicleState At(int32_t id, int32_t lane, double y) { return VehicleState{id, lane, 0, y, 0, 0}; }

constexpr int64_t kSecond = 1'000'000;

// Two sections of [0, 100] m with a 10 m halo: section 0's span ends at 60 m, section 1's
// starts at 40 m.
class HaloCheckTest : public ::testing::Test {
 protected:
  HaloCheckTest() : plan_(2, 0, 100, 10), check_(plan_) {}
  SectionPlan plan_;
  HaloCheck check_;
};

TEST_F(HaloCheckTest, NeighboursInsideTheSpanPass) {
  // One lane: 45 (section 0), 58 (section 1, within section 0's halo), 75.
  const std::vector<VehicleState> frame = {At(1, 1, 45), At(2, 1, 58), At(3, 1, 75)};
  for (int64_t t = 0; t <= 5 * kSecond; t += kSecond / 10) EXPECT_EQ(check_.Check(frame, t), 0);
  EXPECT_EQ(check_.violations(), 0);
  EXPECT_EQ(check_.checked(), 51 * 3);
}

TEST_F(HaloCheckTest, ANeighbourOutsideCountsUntilItsHistoryIsInsideAgain) {
  // Vehicle 2, vehicle 1's preceding, steps out of section 0's span at 1 s and back at 2 s.
  EXPECT_EQ(check_.Check({At(1, 1, 45), At(2, 1, 58), At(3, 1, 75)}, 0), 0);
  EXPECT_EQ(check_.Check({At(1, 1, 45), At(2, 1, 62), At(3, 1, 75)}, kSecond), 1);
  EXPECT_EQ(check_.first_violation_vehicle(), 1);
  EXPECT_EQ(check_.first_violation_time_us(), kSecond);
  const std::vector<VehicleState> back = {At(1, 1, 45), At(2, 1, 58), At(3, 1, 75)};
  EXPECT_EQ(check_.Check(back, 2 * kSecond), 1);  // its last 3.5 s still hold 1 s
  EXPECT_EQ(check_.Check(back, kSecond + kHaloWindowUs), 1);
  EXPECT_EQ(check_.Check(back, kSecond + kHaloWindowUs + 1), 0);
  EXPECT_EQ(check_.violations(), 3);
}

TEST_F(HaloCheckTest, TheSideLaneNearestsOwnNeighboursCount) {
  // The ego (lane 2, 45 m) has lane 1's nearest at 52 m, inside its span; that one's preceding
  // (the ego's slot 1) at 63 m is outside it. Both lane 1 vehicles are section 1's, and their
  // neighbours are inside its span.
  const std::vector<VehicleState> frame = {At(1, 2, 45), At(2, 1, 52), At(3, 1, 63)};
  EXPECT_EQ(check_.Check(frame, 0), 1);
  EXPECT_EQ(check_.first_violation_vehicle(), 1);
  // Within the span, it passes.
  HaloCheck inside(plan_);
  EXPECT_EQ(inside.Check({At(1, 2, 45), At(2, 1, 52), At(3, 1, 59)}, 0), 0);
}

TEST_F(HaloCheckTest, TheEgosOwnHistoryCounts) {
  // Vehicle 1 alone drives from 30 m (outside section 1's span) into section 1.
  EXPECT_EQ(check_.Check({At(1, 1, 30)}, 0), 0);  // section 0 owns it: inside
  EXPECT_EQ(check_.Check({At(1, 1, 52)}, kSecond), 1);
  EXPECT_EQ(check_.Check({At(1, 1, 55)}, kHaloWindowUs), 1);  // 30 m at 0 s is in its window
  EXPECT_EQ(check_.Check({At(1, 1, 58)}, kHaloWindowUs + 1), 0);
}

TEST_F(HaloCheckTest, AFrameNotCountedStillMovesTheHistory) {
  EXPECT_EQ(check_.Check({At(1, 1, 45), At(2, 1, 62)}, 0, /*counted=*/false), 0);
  EXPECT_EQ(check_.checked(), 0);
  EXPECT_EQ(check_.Check({At(1, 1, 45), At(2, 1, 58)}, kSecond), 1);
}

}  // namespace
}  // namespace trajpred::client
