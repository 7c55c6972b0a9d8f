#include "model/dataset/ego_selection.h"

#include <gtest/gtest.h>

#include "tests/tracks/synthetic_traffic.h"

namespace trajpred {
namespace {

using testing::LaneCentre;
using testing::SyntheticVehicle;

// Runs the selection on one vehicle rendered to CSV and read back, so that each edge is tested
// through the file format too. Returns the funnel.
Funnel Select(const SyntheticVehicle& v, const EgoCriteria& criteria = {}) {
  TrackFile file = testing::ParseOrDie(testing::Render({v}, {}));
  Funnel funnel;
  for (const Recording& rec : file.recordings) SelectLaneChangeEgos(rec, criteria, &funnel);
  return funnel;
}

// How far down the funnel the vehicle got: 6 means selected.
int Passed(const Funnel& f) {
  int n = 0;
  while (n < kFunnelSteps && f.passed[n] == 1) ++n;
  return n;
}

// A vehicle that passes every criterion: lanes 2 → 3 at frame 200, 4 ft/frame over frames
// 0–400 (1,600 ft), Local_Y 1,000 at the change, Local_X stepping 12 ft there.
SyntheticVehicle Good() { return testing::Changer(7, 2, 3, 200, 200, 0, 400); }

TEST(EgoSelectionTest, AGoodLaneChangerIsSelected) {
  TrackFile file = testing::ParseOrDie(testing::Render({Good()}, {}));
  Funnel funnel;
  std::vector<Ego> egos = SelectLaneChangeEgos(file.recordings[0], {}, &funnel);
  ASSERT_EQ(egos.size(), 1u);
  EXPECT_EQ(egos[0].track->vehicle_id, 7);
  EXPECT_EQ(egos[0].lane_change_frame, 200);
  EXPECT_EQ(Passed(funnel), 6);
}

TEST(EgoSelectionTest, LaneSetIsAnOption) {
  SyntheticVehicle v = testing::Changer(7, 4, 5, 200, 200, 0, 400);
  EXPECT_EQ(Passed(Select(v)), 1);  // lane 5 is outside the paper's 1–4
  EgoCriteria main_lanes;
  main_lanes.lanes = {1, 2, 3, 4, 5};
  EXPECT_EQ(Passed(Select(v, main_lanes)), 6);
}

TEST(EgoSelectionTest, NoLaneChangeIsRejected) {
  EXPECT_EQ(Passed(Select(testing::Straight(7, 2, 200, 0, 400))), 2);
}

TEST(EgoSelectionTest, TwoLaneChangesAreRejected) {
  SyntheticVehicle v = Good();
  v.lane = [](int32_t f) { return f < 150 ? 1 : f < 250 ? 2 : 3; };
  v.x = [&v](int32_t f) { return LaneCentre(v.lane(f)); };
  EXPECT_EQ(Passed(Select(v)), 2);
  // There and back again is two changes as well.
  v.lane = [](int32_t f) { return f < 150 || f >= 250 ? 2 : 3; };
  EXPECT_EQ(Passed(Select(v)), 2);
}

TEST(EgoSelectionTest, LaneChangeFramesAreTheFirstFramesInTheNewLane) {
  SyntheticVehicle v = Good();
  v.lane = [](int32_t f) { return f < 150 ? 1 : f < 250 ? 2 : 3; };
  TrackFile file = testing::ParseOrDie(testing::Render({v}, {}));
  EXPECT_EQ(LaneChangeFrames(file.recordings[0], file.recordings[0].tracks[0]),
            (std::vector<int32_t>{150, 250}));
}

TEST(EgoSelectionTest, TrajectoryOfExactly1000FtIsRejected) {
  SyntheticVehicle v = testing::Changer(7, 2, 3, 125, 500, 0, 250);  // 250 × 4 ft
  EXPECT_EQ(Passed(Select(v)), 3);
  v.y = [](int32_t f) { return 500 + 4.0 * f + (f == 250 ? 0.001 : 0); };
  EXPECT_EQ(Passed(Select(v)), 6);
}

TEST(EgoSelectionTest, LaneChangeYBoundsAreInclusive) {
  SyntheticVehicle v = Good();
  for (auto [y_at_change, passed] : std::initializer_list<std::pair<double, int>>{
           {300, 6}, {299.999, 4}, {1900, 6}, {1900.001, 4}}) {
    v.y = [y = y_at_change](int32_t f) { return y + 4.0 * (f - 200); };
    EXPECT_EQ(Passed(Select(v)), passed) << y_at_change;
  }
}

TEST(EgoSelectionTest, DivergenceOfExactly10FtIsRejected) {
  SyntheticVehicle v = Good();
  v.x = [](int32_t f) { return f < 200 ? 18.0 : 28.0; };
  EXPECT_EQ(Passed(Select(v)), 5);
  v.x = [](int32_t f) { return f < 200 ? 18.0 : 28.001; };
  EXPECT_EQ(Passed(Select(v)), 6);
}

TEST(EgoSelectionTest, DivergenceWindowIs6SecondsEachSide) {
  SyntheticVehicle v = Good();
  // 5 ft at the change, then 20 ft more at change + 60 (inside) or + 61 (outside).
  v.x = [](int32_t f) { return f < 200 ? 18.0 : f < 260 ? 23.0 : 43.0; };
  EXPECT_EQ(Passed(Select(v)), 6);
  v.x = [](int32_t f) { return f < 200 ? 18.0 : f < 261 ? 23.0 : 43.0; };
  EXPECT_EQ(Passed(Select(v)), 5);
  v.x = [](int32_t f) { return f <= 140 ? -2.0 : f < 200 ? 18.0 : 23.0; };  // − 60: inside
  EXPECT_EQ(Passed(Select(v)), 6);
  v.x = [](int32_t f) { return f <= 139 ? -2.0 : f < 200 ? 18.0 : 23.0; };  // − 61: outside
  EXPECT_EQ(Passed(Select(v)), 5);
}

TEST(EgoSelectionTest, DivergenceWindowIsClippedToTheTrack) {
  // The track starts 20 frames before the change: the window covers what exists.
  SyntheticVehicle v = testing::Changer(7, 2, 3, 200, 1000 - 4 * 20, 180, 600);
  EXPECT_EQ(Passed(Select(v)), 6);
}

TEST(EgoSelectionTest, FunnelCountsEveryVehicle) {
  std::vector<SyntheticVehicle> vs = {Good(), testing::Straight(8, 1, 0, 0, 400),
                                      testing::Changer(9, 4, 5, 200, 200, 0, 400)};
  TrackFile file = testing::ParseOrDie(testing::Render(vs, {}));
  Funnel funnel;
  SelectLaneChangeEgos(file.recordings[0], {}, &funnel);
  EXPECT_EQ(funnel.passed, (std::array<int64_t, kFunnelSteps>{3, 2, 1, 1, 1, 1}));
}

}  // namespace
}  // namespace trajpred
