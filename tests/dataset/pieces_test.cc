#include "model/dataset/pieces.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <map>

#include "tests/tracks/synthetic_traffic.h"

namespace trajpred {
namespace {

using testing::Changer;
using testing::Convoy;
using testing::SyntheticVehicle;

// Five lanes of 30 vehicles, 50 ft apart, all at 4 ft/frame over frames 0–599; vehicle k of
// lane L has id 1 + 30 (L − 1) + k and Local_Y 50 k + 4 f.
constexpr int kPerLane = 30;
int32_t ConvoyId(int lane, int k) { return 1 + kPerLane * (lane - 1) + k; }

std::vector<SyntheticVehicle> Road(int32_t lane4_first_frame = 0) {
  std::vector<SyntheticVehicle> road;
  for (int lane = 1; lane <= 5; ++lane) {
    const int32_t first = lane == 4 ? lane4_first_frame : 0;
    for (const SyntheticVehicle& v :
         Convoy(ConvoyId(lane, 0), lane, lane, 4.0 * first, kPerLane, 50, first, 599)) {
      road.push_back(v);
    }
  }
  return road;
}

// The ego, id 500, at Local_Y 120 + 4 f (20 ft ahead of vehicle 2 of each lane), changing
// from lane 2 to lane 3 at frame 300.
SyntheticVehicle EgoVehicle(int from = 2, int to = 3, int32_t first = 0, int32_t last = 599) {
  return Changer(500, from, to, 300, 120 + 4.0 * first, first, last);
}

struct Result {
  Dataset dataset;
  PieceStats stats;
  std::vector<int64_t> per_ego;
  std::vector<SyntheticVehicle> vehicles;
};

Result Extract(std::vector<SyntheticVehicle> vehicles, const PieceOptions& options = {}) {
  Result r;
  r.vehicles = vehicles;
  TrackFile file = testing::ParseOrDie(testing::Render(vehicles, {}));
  const Recording& rec = file.recordings.at(0);
  Funnel funnel;
  std::vector<Ego> egos;
  if (options.egos == EgoMode::kLaneChange) {
    egos = SelectLaneChangeEgos(rec, {}, &funnel);
  } else {
    for (const Track& t : rec.tracks) egos.push_back({&t, -1});
  }
  FrameIndex frames(rec);
  ExtractPieces(rec, frames, egos, options, 0, 0, &r.dataset, &r.stats, &r.per_ego);
  return r;
}

const SyntheticVehicle& Vehicle(const std::vector<SyntheticVehicle>& vs, int32_t id) {
  for (const SyntheticVehicle& v : vs) {
    if (v.id == id) return v;
  }
  ADD_FAILURE() << "no vehicle " << id;
  return vs.front();
}

TEST(PiecesTest, AllCandidatesOfAGoodEgoAreKept) {
  Result r = Extract([] {
    auto road = Road();
    road.push_back(EgoVehicle());
    return road;
  }());
  EXPECT_EQ(r.stats.candidates, 260);
  EXPECT_EQ(r.stats.kept, 260);
  EXPECT_THAT(r.per_ego, ::testing::ElementsAre(260));
  ASSERT_EQ(r.dataset.size(), 260u);
  EXPECT_EQ(r.dataset.pieces.front().frame, 170);
  EXPECT_EQ(r.dataset.pieces.back().frame, 429);
  // Slots: before the change the ego is in lane 2 (left 1, right 3), from frame 300 in lane 3.
  for (const PieceInfo& p : r.dataset.pieces) {
    const int lane = p.frame < 300 ? 2 : 3;
    EXPECT_EQ(p.vehicle_id, 500);
    EXPECT_EQ(p.lane_change_frame, 300);
    EXPECT_THAT(
        p.neighbour_ids,
        ::testing::ElementsAre(ConvoyId(lane - 1, 1), ConvoyId(lane - 1, 2), ConvoyId(lane - 1, 3),
                               ConvoyId(lane, 2), 500, ConvoyId(lane, 3), ConvoyId(lane + 1, 1),
                               ConvoyId(lane + 1, 2), ConvoyId(lane + 1, 3)))
        << p.frame;
    EXPECT_EQ(p.slots, kAllSlots);
    EXPECT_EQ(p.lane, lane);
  }
}

TEST(PiecesTest, TensorsAreEgoCentredHistoriesAndFuture) {
  auto road = Road();
  road.push_back(EgoVehicle());
  Result r = Extract(road);
  ASSERT_EQ(r.dataset.size(), 260u);
  const SyntheticVehicle& ego = Vehicle(road, 500);
  for (size_t i : {0, 100, 129, 130, 131, 259}) {
    const PieceInfo& p = r.dataset.pieces[i];
    const int32_t t = p.frame;
    const float* scene = r.dataset.scene(i);
    for (int s = 0; s < kSlots; ++s) {
      const SyntheticVehicle& v = Vehicle(road, p.neighbour_ids[s]);
      for (int k = 0; k < kHistoryPoints; ++k) {
        const int32_t f = t - 30 + 2 * k;
        EXPECT_FLOAT_EQ(scene[SceneIndex(s, k, 0)], v.x(f) - ego.x(t)) << t << " " << s << " " << k;
        EXPECT_FLOAT_EQ(scene[SceneIndex(s, k, 1)], v.y(f) - ego.y(t)) << t << " " << s << " " << k;
      }
    }
    for (int k = 0; k < kFuturePoints; ++k) {
      const int32_t f = t + 5 * (k + 1);
      EXPECT_FLOAT_EQ(r.dataset.future(i)[FutureIndex(k, 0)], ego.x(f) - ego.x(t));
      EXPECT_FLOAT_EQ(r.dataset.future(i)[FutureIndex(k, 1)], ego.y(f) - ego.y(t));
    }
  }
  // By hand, at t = 300 (piece 130; the ego is just in lane 3, x 30, y 1,320): the own-lane
  // leader (lane 3, k 3: y 150 + 4 f) was 90 ft behind this origin 3 s earlier, 0 ft aside; the ego
  // itself was 12 ft to the left and 120 ft behind; 5 s later it is 200 ft ahead.
  const float* scene = r.dataset.scene(130);
  EXPECT_EQ(r.dataset.pieces[130].frame, 300);
  EXPECT_FLOAT_EQ(scene[SceneIndex(5, 0, 1)], -90);
  EXPECT_FLOAT_EQ(scene[SceneIndex(5, 15, 1)], 30);
  EXPECT_FLOAT_EQ(scene[SceneIndex(5, 0, 0)], 0);
  EXPECT_FLOAT_EQ(scene[SceneIndex(kEgoSlot, 0, 0)], -12);
  EXPECT_FLOAT_EQ(scene[SceneIndex(kEgoSlot, 0, 1)], -120);
  EXPECT_FLOAT_EQ(scene[SceneIndex(kEgoSlot, 15, 0)], 0);
  EXPECT_FLOAT_EQ(r.dataset.future(130)[FutureIndex(9, 1)], 200);
  EXPECT_FLOAT_EQ(r.dataset.future(130)[FutureIndex(9, 0)], 0);
}

TEST(PiecesTest, MissingNeighbourDropsTheCandidate) {
  // From lane 1 (no left lane) to lane 2: only the 130 frames after the change are complete.
  auto road = Road();
  road.push_back(EgoVehicle(1, 2));
  Result r = Extract(road);
  EXPECT_EQ(r.stats.neighbour_missing, 130);
  EXPECT_EQ(r.stats.kept, 130);
  EXPECT_EQ(r.dataset.pieces.front().frame, 300);
}

TEST(PiecesTest, TooShortEgoHistoryDropsTheCandidate) {
  // The ego appears at frame 160: t − 30 < 160 for t in 170–189.
  auto road = Road();
  road.push_back(EgoVehicle(2, 3, 160));
  Result r = Extract(road);
  EXPECT_EQ(r.stats.ego_history_short, 20);
  EXPECT_EQ(r.stats.kept, 240);
  EXPECT_EQ(r.dataset.pieces.front().frame, 190);
}

TEST(PiecesTest, TooShortFutureDropsTheCandidate) {
  // The ego leaves after frame 400: t + 50 > 400 for t in 351–429.
  auto road = Road();
  road.push_back(EgoVehicle(2, 3, 0, 400));
  Result r = Extract(road);
  EXPECT_EQ(r.stats.ego_future_short, 79);
  EXPECT_EQ(r.stats.kept, 181);
  EXPECT_EQ(r.dataset.pieces.back().frame, 350);
}

TEST(PiecesTest, TooShortNeighbourHistoryDropsTheCandidate) {
  // Lane 4 (the right lane after the change) appears at frame 290: t − 30 < 290 for t in 300–319.
  auto road = Road(290);
  road.push_back(EgoVehicle());
  Result r = Extract(road);
  EXPECT_EQ(r.stats.neighbour_history_short, 20);
  EXPECT_EQ(r.stats.kept, 240);
}

TEST(PiecesTest, FrameBoundsAreInclusive) {
  auto road = Road();
  road.push_back(EgoVehicle());
  PieceOptions o;
  o.first_frame = 200;
  o.last_frame = 250;
  Result r = Extract(road, o);
  EXPECT_EQ(r.stats.outside_frames, 209);
  EXPECT_EQ(r.stats.kept, 51);
  EXPECT_EQ(r.dataset.pieces.front().frame, 200);
  EXPECT_EQ(r.dataset.pieces.back().frame, 250);
}

TEST(PiecesTest, EveryVehicleModeWithStride) {
  // Three lanes of three vehicles side by side: only the middle one of lane 2 has all eight.
  std::vector<SyntheticVehicle> road = Convoy(1, 1, 3, 0, 3, 50, 0, 599);
  PieceOptions o;
  o.egos = EgoMode::kEveryVehicle;
  o.stride = 10;
  Result r = Extract(road, o);
  EXPECT_EQ(r.stats.kept, 52);  // t = 30, 40, …, 540
  for (const PieceInfo& p : r.dataset.pieces) {
    EXPECT_EQ(p.vehicle_id, 5);
    EXPECT_EQ(p.lane_change_frame, -1);
    EXPECT_EQ((p.frame - 30) % 10, 0);
  }
  o.stride = 7;
  EXPECT_EQ(Extract(road, o).stats.kept, 75);  // t = 30, 37, …, 548
  o.lanes = {1, 3};
  Result none = Extract(road, o);
  EXPECT_EQ(none.stats.kept, 0);
  EXPECT_EQ(none.stats.ego_lane_not_in_set, 3 * 75);  // vehicles 4, 5 and 6 of lane 2
}

TEST(PiecesTest, NeighbourColumnsModeAndDisagreementCounts) {
  // With geometric Preceding/Following columns, both modes agree everywhere.
  auto road = Road();
  road.push_back(EgoVehicle());
  Result r = Extract(road);
  EXPECT_EQ(r.stats.compared, 260);
  EXPECT_EQ(r.stats.any_slot_differs, 0);
  PieceOptions columns;
  columns.neighbours = NeighbourMode::kColumns;
  EXPECT_EQ(Extract(road, columns).stats.kept, 260);
}

// The same three lanes of three vehicles with every vehicle as ego: present neighbours are 8 for
// the middle one, 5 for the others of the middle lane and row, 3 for the corners.
TEST(PiecesTest, EveryVehicleModeKeepsEmptySlotsDownToMinNeighbours) {
  std::vector<SyntheticVehicle> road = Convoy(1, 1, 3, 0, 3, 50, 0, 599);
  PieceOptions o;
  o.egos = EgoMode::kEveryVehicle;
  o.stride = 10;
  o.min_neighbours = 0;
  Result r = Extract(road, o);
  EXPECT_EQ(r.stats.kept, 9 * 52);
  EXPECT_EQ(r.stats.neighbour_missing, 0);
  EXPECT_THAT(r.stats.kept_by_present,
              ::testing::ElementsAre(0, 0, 0, 4 * 52, 0, 4 * 52, 0, 0, 52));
  EXPECT_EQ(r.stats.short_history_slots, 0);
  for (size_t i = 0; i < r.dataset.size(); ++i) {
    const PieceInfo& p = r.dataset.pieces[i];
    EXPECT_EQ(p.lane, (p.vehicle_id - 1) / 3 + 1);
    for (int s = 0; s < kSlots; ++s) {
      // A slot is empty exactly where no vehicle was found, and its scene values are zero.
      EXPECT_EQ(SlotPresent(p.slots, s), p.neighbour_ids[s] != kNoNeighbourId) << i << " " << s;
      if (SlotPresent(p.slots, s)) continue;
      for (int k = 0; k < kHistoryPoints; ++k) {
        EXPECT_EQ(r.dataset.scene(i)[SceneIndex(s, k, 0)], 0);
        EXPECT_EQ(r.dataset.scene(i)[SceneIndex(s, k, 1)], 0);
      }
    }
  }
  // Vehicle 1 (lane 1, the rearmost): its own leader (2) and the right lane's nearest (4) and
  // preceding (5); no left lane, nothing behind.
  const PieceInfo& first = r.dataset.pieces.front();
  ASSERT_EQ(first.vehicle_id, 1);
  EXPECT_EQ(first.slots, SlotBit(kEgoSlot) | SlotBit(5) | SlotBit(7) | SlotBit(8));
  EXPECT_THAT(first.neighbour_ids, ::testing::ElementsAre(-1, -1, -1, -1, 1, 2, -1, 4, 5));
  EXPECT_FLOAT_EQ(r.dataset.scene(0)[SceneIndex(7, 15, 0)], 12);  // one lane to the right

  o.min_neighbours = 5;
  Result five = Extract(road, o);
  EXPECT_EQ(five.stats.kept, 5 * 52);
  EXPECT_EQ(five.stats.neighbour_missing, 4 * 52);
  EXPECT_THAT(five.stats.kept_by_present, ::testing::ElementsAre(0, 0, 0, 0, 0, 4 * 52, 0, 0, 52));
  o.min_neighbours = 8;  // the paper's: the middle vehicle alone, as without the option
  Result eight = Extract(road, o);
  EXPECT_EQ(eight.stats.kept, 52);
  EXPECT_EQ(eight.stats.neighbour_missing, 8 * 52);
}

// A neighbour whose history is shorter than 3 s is an empty slot: with min_neighbours below 8
// the candidates it dropped are kept with its slot empty, and counted.
TEST(PiecesTest, NeighbourWithShortHistoryIsAnEmptySlot) {
  // Lane 4 (the right lane after the change) appears at frame 290: for t in 300–319 its three
  // vehicles around the ego lack their 3 s history.
  auto road = Road(290);
  road.push_back(EgoVehicle());
  PieceOptions o;
  o.min_neighbours = 0;
  Result r = Extract(road, o);
  EXPECT_EQ(r.stats.neighbour_history_short, 0);
  EXPECT_EQ(r.stats.kept, 260);
  EXPECT_EQ(r.stats.kept_by_present[5], 20);
  EXPECT_EQ(r.stats.kept_by_present[8], 240);
  EXPECT_EQ(r.stats.short_history_slots, 60);
  for (size_t i = 0; i < r.dataset.size(); ++i) {
    const PieceInfo& p = r.dataset.pieces[i];
    const bool short_right = p.frame >= 300 && p.frame < 320;
    EXPECT_EQ(p.slots,
              short_right ? kAllSlots & ~(SlotBit(6) | SlotBit(7) | SlotBit(8)) : kAllSlots)
        << p.frame;
    if (short_right) {
      // The vehicles are named, though their slots are empty.
      EXPECT_EQ(p.neighbour_ids[7], ConvoyId(4, 2)) << p.frame;
      EXPECT_EQ(r.dataset.scene(i)[SceneIndex(7, 0, 1)], 0);
    }
  }
  o.min_neighbours = 6;
  Result six = Extract(road, o);
  EXPECT_EQ(six.stats.neighbour_history_short, 20);
  EXPECT_EQ(six.stats.kept, 240);
  EXPECT_EQ(six.stats.short_history_slots, 0);
}

}  // namespace
}  // namespace trajpred
