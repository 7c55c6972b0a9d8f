// StreamTracks: resampling 10 Hz, 5 Hz and jittered feeds onto the 0.2 s grid, the dataset
// builder's neighbours, refused frames leaving the state alone, and bounded memory.
#include "server/stream/stream_tracks.h"

#include <cmath>
#include <limits>
#include <vector>

#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace trajpred::server {
namespace {

using ::testing::HasSubstr;

constexpr double kSpeed = 25.0;  // m/s, every vehicle
constexpr double kLaneWidth = 3.7;

double LaneX(int lane) { return kLaneWidth * (lane - 1) + 1.8; }

// Three lanes × three vehicles at y = 0, 20, 40 m (ids lane·10 + k), all at kSpeed; the ego is
// 21, the middle of lane 2, with all eight neighbours.
StreamFrameIn Traffic(int64_t frame_id, int64_t time_us, double lateral_drift = 0) {
  StreamFrameIn f;
  f.frame_id = frame_id;
  f.time_us = time_us;
  const double s = kSpeed * static_cast<double>(time_us) / 1e6;
  for (int lane = 1; lane <= 3; ++lane) {
    for (int k = 0; k < 3; ++k) {
      f.vehicles.push_back({lane * 10 + k, lane, LaneX(lane) + lateral_drift * s, 20.0 * k + s});
    }
  }
  return f;
}

const StreamVehicleScene& Vehicle(const StreamBatch& b, int32_t id) {
  for (const StreamVehicleScene& v : b.vehicles) {
    if (v.vehicle_id == id) return v;
  }
  ADD_FAILURE() << "vehicle " << id << " not in the batch";
  static StreamVehicleScene none;
  return none;
}

const float* SceneOf(const StreamBatch& b, int32_t id) {
  for (size_t k = 0; k < b.scene_of.size(); ++k) {
    if (b.vehicles[b.scene_of[k]].vehicle_id == id) return b.scenes.data() + k * kSceneFloats;
  }
  return nullptr;
}

// Feeds `seconds` of traffic at `hz`, each time offset by jitter(frame) µs.
StreamTracks Feed(double hz, double seconds, int64_t (*jitter)(int) = nullptr) {
  StreamTracks tracks;
  const int frames = static_cast<int>(std::lround(seconds * hz)) + 1;
  for (int i = 0; i < frames; ++i) {
    int64_t t = 10'000'000 + static_cast<int64_t>(std::llround(i * 1e6 / hz));
    if (jitter != nullptr && i + 1 < frames) t += jitter(i);  // the newest frame is on time
    EXPECT_TRUE(tracks.Ingest(Traffic(i, t)).ok()) << i;
  }
  return tracks;
}

void ExpectTrafficScene(const float* scene, double tolerance_ft) {
  ASSERT_NE(scene, nullptr);
  const double ft = 1 / kMetresPerFoot;
  // slot → (lane, k) of its vehicle for ego 21.
  const int lane_of[kSlots] = {1, 1, 1, 2, 2, 2, 3, 3, 3};
  const int k_of[kSlots] = {0, 1, 2, 0, 1, 2, 0, 1, 2};
  for (int s = 0; s < kSlots; ++s) {
    for (int p = 0; p < kHistoryPoints; ++p) {
      const double back = (kHistoryPoints - 1 - p) * 0.2 * kSpeed;
      EXPECT_NEAR(scene[SceneIndex(s, p, 0)], (LaneX(lane_of[s]) - LaneX(2)) * ft, tolerance_ft)
          << "slot " << s + 1 << " point " << p;
      EXPECT_NEAR(scene[SceneIndex(s, p, 1)], (20.0 * (k_of[s] - 1) - back) * ft, tolerance_ft)
          << "slot " << s + 1 << " point " << p;
    }
  }
}

TEST(StreamTracks, TenHertzFeedGivesTheExactGridScene) {
  StreamTracks tracks = Feed(10, 3.0);
  StreamBatch b = tracks.Build();
  EXPECT_EQ(b.frame_id, 30);
  const StreamVehicleScene& ego = Vehicle(b, 21);
  EXPECT_TRUE(ego.model_scene) << ego.reason;
  EXPECT_THAT(ego.neighbour_ids, ::testing::ElementsAre(10, 11, 12, 20, 21, 22, 30, 31, 32));
  ExpectTrafficScene(SceneOf(b, 21), 1e-3);
  // The outer vehicles lack a lane on one side.
  EXPECT_FALSE(Vehicle(b, 11).model_scene);
  EXPECT_THAT(Vehicle(b, 11).reason, HasSubstr("slots 1 (left-lane following), 2"));
  EXPECT_TRUE(Vehicle(b, 11).ego_history);
  EXPECT_EQ(b.scene_of.size(), 1u);
  EXPECT_EQ(b.ego_scene_of.size(), 8u);
}

// A model is asked only for the slots it reads: one that reads the ego alone gets every vehicle
// with the ego slot alone, one trained with empty slots every vehicle with the outer lanes'
// missing slots empty, one of complete scenes the middle vehicle only.
TEST(StreamTracks, EachModelIsAskedForTheSlotsItReads) {
  StreamTracks tracks = Feed(10, 3.0);
  const StreamBatch ego_only = tracks.Build(SlotUse::kEgoOnly);
  ASSERT_EQ(ego_only.scene_of.size(), 9u);
  EXPECT_TRUE(ego_only.ego_scene_of.empty());
  for (SlotMask m : ego_only.masks) EXPECT_EQ(m, SlotBit(kEgoSlot));
  const float* alone = SceneOf(ego_only, 21);
  ASSERT_NE(alone, nullptr);
  const StreamBatch complete = tracks.Build(SlotUse::kCompleteScenes);
  const float* full = SceneOf(complete, 21);
  ASSERT_NE(full, nullptr);
  for (int s = 0; s < kSlots; ++s) {
    for (int p = 0; p < kHistoryPoints; ++p) {
      for (int c = 0; c < kCoords; ++c) {
        EXPECT_EQ(alone[SceneIndex(s, p, c)], s == kEgoSlot ? full[SceneIndex(s, p, c)] : 0.0f);
      }
    }
  }

  const StreamBatch masked = tracks.Build(SlotUse::kEmptySlots);
  ASSERT_EQ(masked.scene_of.size(), 9u);
  EXPECT_EQ(Vehicle(masked, 21).slot_mask, kAllSlots);
  ExpectTrafficScene(SceneOf(masked, 21), 1e-3);
  // 11 drives in lane 1: slots 1-3, the left lane, are empty.
  EXPECT_EQ(Vehicle(masked, 11).slot_mask, 0x1F8);
  EXPECT_TRUE(Vehicle(masked, 11).reason.empty());
  const float* edge = SceneOf(masked, 11);
  ASSERT_NE(edge, nullptr);
  for (int p = 0; p < kHistoryPoints; ++p) EXPECT_EQ(edge[SceneIndex(0, p, 1)], 0.0f) << p;
}

// A neighbour without its 3 s history is an empty slot to a model trained with empty slots, and
// a vehicle without its own is listed for every model, naming its own slot.
TEST(StreamTracks, AShortHistoryIsAnEmptySlotOrAnIncompleteEgo) {
  StreamTracks tracks;
  for (int i = 0; i <= 30; ++i) {
    StreamFrameIn f = Traffic(i, 1'000'000 + i * 100'000);
    if (i < 20) {  // 22, the ego's leader, appears 1 s before the end
      std::erase_if(f.vehicles, [](const StreamObservation& v) { return v.id == 22; });
    }
    ASSERT_TRUE(tracks.Ingest(f).ok()) << i;
  }
  const StreamBatch masked = tracks.Build(SlotUse::kEmptySlots);
  EXPECT_EQ(Vehicle(masked, 21).slot_mask, kAllSlots & ~SlotBit(5));
  EXPECT_TRUE(Vehicle(masked, 21).model_scene);
  EXPECT_FALSE(Vehicle(masked, 22).model_scene);
  EXPECT_THAT(Vehicle(masked, 22).reason,
              HasSubstr("slot 5 (ego) vehicle 22: seen for 1 s of the 3 s history"));
  EXPECT_FALSE(Vehicle(tracks.Build(SlotUse::kEgoOnly), 22).model_scene);
  const StreamBatch complete = tracks.Build(SlotUse::kCompleteScenes);
  EXPECT_FALSE(Vehicle(complete, 21).model_scene);
  EXPECT_THAT(Vehicle(complete, 21).reason, HasSubstr("slot 6 (own-lane preceding) vehicle 22"));
}

TEST(StreamTracks, OneFrameShortOfThreeSecondsIsIncomplete) {
  StreamTracks tracks = Feed(10, 2.9);
  StreamBatch b = tracks.Build();
  const StreamVehicleScene& ego = Vehicle(b, 21);
  EXPECT_FALSE(ego.model_scene);
  EXPECT_FALSE(ego.ego_history);
  EXPECT_THAT(ego.reason, HasSubstr("seen for 2.9 s of the 3 s history"));
}

TEST(StreamTracks, FiveHertzFeedGivesTheSameScene) {
  StreamTracks tracks = Feed(5, 3.0);
  StreamBatch b = tracks.Build();
  EXPECT_TRUE(Vehicle(b, 21).model_scene) << Vehicle(b, 21).reason;
  ExpectTrafficScene(SceneOf(b, 21), 1e-3);
}

TEST(StreamTracks, JitteredTimestampsAreInterpolated) {
  // ±8 ms on a 10 Hz feed: linear motion, so interpolation recovers the grid positions.
  StreamTracks tracks = Feed(10, 3.0, [](int i) -> int64_t { return (i % 3 - 1) * 8000; });
  StreamBatch b = tracks.Build();
  EXPECT_TRUE(Vehicle(b, 21).model_scene) << Vehicle(b, 21).reason;
  ExpectTrafficScene(SceneOf(b, 21), 1e-3);
}

TEST(StreamTracks, InterpolatesLateralMotionBetweenSamples) {
  // A 5 Hz feed offset by 0.1 s from the grid: every grid point lies between two samples.
  StreamTracks tracks;
  for (int i = 0; i <= 16; ++i) {
    const int64_t t = 1'000'000 + i * 200'000 + (i == 16 ? 0 : 100'000);
    ASSERT_TRUE(tracks.Ingest(Traffic(i, t, 0.04)).ok());
  }
  StreamBatch b = tracks.Build();
  const float* scene = SceneOf(b, 21);
  ASSERT_NE(scene, nullptr) << Vehicle(b, 21).reason;
  // Ego-centred: the ego's own x drifts by 0.04 m per metre travelled.
  for (int p = 0; p < kHistoryPoints; ++p) {
    const double back = (kHistoryPoints - 1 - p) * 0.2 * kSpeed;
    EXPECT_NEAR(scene[SceneIndex(kEgoSlot, p, 0)], -0.04 * back / kMetresPerFoot, 1e-3) << p;
  }
}

TEST(StreamTracks, BackwardsAndRepeatedTimesAreRefusedNamingTheFrame) {
  StreamTracks tracks = Feed(10, 1.0);
  const StreamBatch before = tracks.Build();
  absl::Status back = tracks.Ingest(Traffic(77, 10'500'000));
  EXPECT_EQ(back.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(back.message(), HasSubstr("frame 77: time_us 10500000 is before the previous "
                                        "frame's (frame 10 at 11000000)"));
  absl::Status repeat = tracks.Ingest(Traffic(78, 11'000'000));
  EXPECT_THAT(repeat.message(), HasSubstr("frame 78: time_us 11000000 repeats"));
  const StreamBatch after = tracks.Build();
  EXPECT_EQ(after.frame_id, before.frame_id);
  EXPECT_EQ(after.time_us, before.time_us);
  EXPECT_EQ(after.vehicles.size(), before.vehicles.size());
  // The stream goes on after a refused frame.
  EXPECT_TRUE(tracks.Ingest(Traffic(11, 11'100'000)).ok());
}

// Traffic's positions at any time: where the vehicles are at time 0.
StreamFrameIn TrafficAt(int64_t frame_id, int64_t time_us) {
  StreamFrameIn f = Traffic(frame_id, 0);
  f.time_us = time_us;
  return f;
}

TEST(StreamTracks, TimesBeyondTheRangeAreRefusedAndTheStreamGoesOn) {
  StreamTracks tracks;
  for (int64_t t :
       {std::numeric_limits<int64_t>::min(), std::numeric_limits<int64_t>::min() + 1,
        -kStreamMaxAbsTimeUs - 1, kStreamMaxAbsTimeUs + 1, std::numeric_limits<int64_t>::max()}) {
    absl::Status s = tracks.Ingest(TrafficAt(9, t));
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << t;
    EXPECT_THAT(s.message(), HasSubstr(absl::StrCat("frame 9: time_us ", t, " is beyond")));
    EXPECT_EQ(tracks.tracked(), 0);
  }
  // The extremes themselves are times: the tracks survive them and Build answers.
  ASSERT_TRUE(tracks.Ingest(TrafficAt(1, -kStreamMaxAbsTimeUs)).ok());
  StreamBatch b = tracks.Build();
  ASSERT_EQ(b.vehicles.size(), 9u);
  EXPECT_THAT(Vehicle(b, 21).reason, HasSubstr("seen for 0 s of the 3 s history"));
}

TEST(StreamTracks, FramesFarApartBreakTheHistory) {
  // 2·10^18 µs between two frames: the gap is reported, not wrapped around into a small one.
  StreamTracks tracks;
  ASSERT_TRUE(tracks.Ingest(TrafficAt(1, -kStreamMaxAbsTimeUs)).ok());
  ASSERT_TRUE(tracks.Ingest(TrafficAt(2, kStreamMaxAbsTimeUs)).ok());
  StreamBatch b = tracks.Build();
  EXPECT_FALSE(Vehicle(b, 21).model_scene);
  EXPECT_FALSE(Vehicle(b, 21).ego_history);
  EXPECT_THAT(Vehicle(b, 21).reason, HasSubstr("its history has a gap of 2e+12 s"));

  // 10^19 µs apart does not fit in int64: refused, rather than wrapped into a gap that passes.
  StreamTracks wide;
  EXPECT_TRUE(wide.Ingest(TrafficAt(1, -5'000'000'000'000'000'000)).code() ==
              absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(wide.Ingest(TrafficAt(2, 5'000'000'000'000'000'000)).message(),
              HasSubstr("frame 2: time_us 5000000000000000000 is beyond"));
  for (const StreamVehicleScene& v : wide.Build().vehicles) EXPECT_FALSE(v.ego_history);
}

TEST(StreamTracks, ANeighbourFarFromTheEgoIsRefusedAsForUnaryScenes) {
  // Vehicle 22 (the ego's preceding) drives 9,000 km ahead of the others: a full history, but
  // not one neighbourhood.
  StreamTracks tracks;
  for (int i = 0; i <= 30; ++i) {
    StreamFrameIn f = Traffic(i, 1'000'000 + i * 100'000);
    f.vehicles[5].y += 9e6;
    ASSERT_TRUE(tracks.Ingest(f).ok());
  }
  StreamBatch b = tracks.Build();
  const StreamVehicleScene& ego = Vehicle(b, 21);
  EXPECT_EQ(ego.neighbour_ids[5], 22);
  EXPECT_FALSE(ego.model_scene);
  EXPECT_THAT(ego.reason,
              HasSubstr("slot 6 (own-lane preceding) vehicle 22: history point 0 y is"));
  EXPECT_THAT(ego.reason, HasSubstr("m from the ego's position now (at most 1000 m"));
  EXPECT_TRUE(ego.ego_history);  // the ego alone is fine for a fallback

  // A vehicle whose own history jumps 9,000 km has no usable history at all.
  StreamTracks jump;
  for (int i = 0; i <= 30; ++i) {
    StreamFrameIn f = Traffic(i, 1'000'000 + i * 100'000);
    if (i == 30) f.vehicles[4].x += 9e6;
    ASSERT_TRUE(jump.Ingest(f).ok());
  }
  const StreamBatch jumped_batch = jump.Build();
  const StreamVehicleScene& jumped = Vehicle(jumped_batch, 21);
  EXPECT_FALSE(jumped.model_scene);
  EXPECT_FALSE(jumped.ego_history);
  EXPECT_THAT(jumped.reason, HasSubstr("vehicle 21: history point 0 x is"));
  EXPECT_THAT(jumped.reason, HasSubstr("m from its own position now"));
}

TEST(StreamTracks, BadVehiclesAreRefusedNamingTheVehicle) {
  StreamTracks tracks = Feed(10, 0.5);
  const int tracked = tracks.tracked();
  auto refused = [&](StreamFrameIn f, const std::string& what) {
    absl::Status s = tracks.Ingest(f);
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << what;
    EXPECT_THAT(s.message(), HasSubstr(what));
  };
  StreamFrameIn dup = Traffic(100, 20'000'000);
  dup.vehicles[3].id = dup.vehicles[5].id;
  refused(dup, "frame 100: vehicle id 22 appears more than once");
  StreamFrameIn nan = Traffic(101, 20'000'000);
  nan.vehicles[2].y = std::numeric_limits<double>::quiet_NaN();
  refused(nan, "frame 101: vehicles[2] (id 12): y is NaN");
  StreamFrameIn inf = Traffic(102, 20'000'000);
  inf.vehicles[0].x = -std::numeric_limits<double>::infinity();
  refused(inf, "frame 102: vehicles[0] (id 10): x is infinite");
  StreamFrameIn far = Traffic(103, 20'000'000);
  far.vehicles[1].x = 3e7;
  refused(far, "frame 103: vehicles[1] (id 11): x = 3e+07 m is beyond");
  StreamFrameIn zero = Traffic(104, 20'000'000);
  zero.vehicles[4].id = 0;
  refused(zero, "frame 104: vehicles[4] (id 0): id must be > 0");
  StreamFrameIn lane = Traffic(105, 20'000'000);
  lane.vehicles[4].lane = -2;
  refused(lane, "lane must be >= 0");
  StreamFrameIn many;
  many.frame_id = 106;
  many.time_us = 20'000'000;
  for (int i = 1; i <= 1001; ++i) many.vehicles.push_back({i, 1, 0, 10.0 * i});
  refused(many, "frame 106: 1001 vehicles is more than this server's limit of 1000 per frame");
  EXPECT_EQ(tracks.tracked(), tracked);
  EXPECT_EQ(tracks.Build().frame_id, 5);
}

TEST(StreamTracks, AGapInAHistoryIsNamed) {
  StreamTracks tracks;
  for (int i = 0; i <= 30; ++i) {
    StreamFrameIn f = Traffic(i, i * 100'000);
    if (i >= 10 && i < 17) f.vehicles.erase(f.vehicles.begin() + 5);  // vehicle 22 for 0.7 s
    ASSERT_TRUE(tracks.Ingest(f).ok());
  }
  StreamBatch b = tracks.Build();
  EXPECT_THAT(Vehicle(b, 21).reason,
              HasSubstr("slot 6 (own-lane preceding) vehicle 22: its history has a gap of 0.8 s"));
}

TEST(StreamTracks, MemoryIsBounded) {
  StreamTracksOptions options;
  options.max_vehicles = 10;
  options.max_tracked = 25;
  options.forget_after_us = 1'000'000;
  StreamTracks tracks(options);
  // Ten new vehicles every frame: without bounds 10 000 tracks would pile up.
  for (int i = 0; i < 1000; ++i) {
    StreamFrameIn f;
    f.frame_id = i;
    f.time_us = i * 100'000;
    for (int k = 0; k < 10; ++k) f.vehicles.push_back({i * 10 + k + 1, 1, 0, 10.0 * k});
    ASSERT_TRUE(tracks.Ingest(f).ok());
    ASSERT_LE(tracks.tracked(), 25);
  }
  // Vehicles not seen for longer than forget_after are dropped even under the cap.
  StreamTracks slow;
  ASSERT_TRUE(slow.Ingest(Traffic(0, 0)).ok());
  EXPECT_EQ(slow.tracked(), 9);
  StreamFrameIn one;
  one.frame_id = 1;
  one.time_us = 1'500'000;
  one.vehicles.push_back({99, 1, 0, 0});
  ASSERT_TRUE(slow.Ingest(one).ok());
  EXPECT_EQ(slow.tracked(), 1);
}

TEST(StreamTracks, NeighboursAreTheDatasetBuildersOnTheSameFrame) {
  StreamTracks tracks;
  StreamFrameIn f;
  f.frame_id = 1;
  f.time_us = 1;
  // Irregular traffic, ids out of order.
  const int lanes[] = {2, 1, 3, 2, 2, 1, 3, 3, 1, 2, 4};
  for (int i = 0; i < 11; ++i)
    f.vehicles.push_back({50 - i, lanes[i], LaneX(lanes[i]), 7.3 * i * (i % 3 + 1)});
  ASSERT_TRUE(tracks.Ingest(f).ok());
  std::vector<VehicleState> frame;
  for (const StreamObservation& v : f.vehicles) frame.push_back({v.id, v.lane, v.x, v.y, 0, 0});
  for (const StreamVehicleScene& v : tracks.Build().vehicles) {
    absl::StatusOr<Neighbours> n = FindNeighbours(frame, v.vehicle_id, NeighbourMode::kGeometric);
    ASSERT_TRUE(n.ok());
    EXPECT_EQ(v.neighbour_ids, n->ids) << v.vehicle_id;
  }
}

}  // namespace
}  // namespace trajpred::server
