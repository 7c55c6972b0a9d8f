// The shared US-101 chunk (../shared/data/ngsim/README.md): its documented facts, and pieces
// checked against its raw rows, read here independently of the pipeline's reader.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "model/dataset/dataset_builder.h"
#include "util/file_io.h"

namespace trajpred {
namespace {

const std::string kChunk =
    std::string(TRAJPRED_SHARED_DATA_DIR) + "/ngsim/us101-0750am-0805am-first65535.csv";

#define SKIP_WITHOUT_CHUNK()                                                               \
  if (!std::filesystem::exists(kChunk)) {                                                  \
    GTEST_SKIP() << "the shared NGSIM chunk is absent (" << kChunk << "); configure with " \
                 << "-DTRAJPRED_SHARED_DATA_DIR=/path/to/shared/data";                     \
  }

struct Raw {
  double x, y;
  int lane;
};

// (vehicle, frame) → row, straight from the CSV with the standard library.
std::map<std::pair<int, int>, Raw> RawRows() {
  std::map<std::pair<int, int>, Raw> rows;
  std::ifstream in(kChunk);
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    for (std::string field; std::getline(ss, field, ',');) f.push_back(field);
    rows[{std::stoi(f[0]), std::stoi(f[1])}] = {std::stod(f[4]), std::stod(f[5]), std::stoi(f[13])};
  }
  return rows;
}

TEST(SharedChunkTest, FactsOfTheDataReadmeHold) {
  SKIP_WITHOUT_CHUNK();
  absl::StatusOr<std::string> bytes = ReadFileBytes(kChunk);
  ASSERT_TRUE(bytes.ok());
  absl::StatusOr<TrackFile> file = ParseNgsim(kChunk, *bytes, {});
  ASSERT_TRUE(file.ok()) << file.status();
  EXPECT_EQ(file->report.shape, TrackFileShape::kNgsimPeriodCsv);
  EXPECT_EQ(file->report.rows_accepted, 65535);
  EXPECT_EQ(file->report.rows_rejected, 0);
  ASSERT_EQ(file->recordings.size(), 1u);
  const Recording& rec = file->recordings[0];
  ASSERT_EQ(rec.tracks.size(), 149u);
  EXPECT_EQ(rec.tracks.front().vehicle_id, 2);
  EXPECT_EQ(rec.tracks.back().vehicle_id, 233);
  EXPECT_EQ(rec.tracks.back().size, 237u);
  int32_t lo = INT32_MAX, hi = INT32_MIN;
  int once = 0, more = 0;
  std::set<int32_t> lanes;
  for (const Track& t : rec.tracks) {
    lo = std::min(lo, t.first_frame);
    hi = std::max(hi, t.last_frame());
    const size_t changes = LaneChangeFrames(rec, t).size();
    once += changes == 1;
    more += changes > 1;
    for (size_t i = 0; i < t.size; ++i) lanes.insert(rec.rows[t.begin + i].lane);
  }
  EXPECT_EQ(lo, 8);
  EXPECT_EQ(hi, 1144);
  EXPECT_EQ(once, 22);
  EXPECT_EQ(more, 28);
  EXPECT_EQ(lanes, (std::set<int32_t>{1, 2, 3, 4, 5, 6, 7, 8}));
}

class SharedChunkPiecesTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!std::filesystem::exists(kChunk)) return;
    DatasetBuildOptions o;
    o.pieces.last_frame = 540;
    absl::StatusOr<DatasetBuild> b = BuildDataset({{kChunk}}, o, nullptr);
    ASSERT_TRUE(b.ok()) << b.status();
    build_ = new DatasetBuild(*std::move(b));
    raw_ = new std::map<std::pair<int, int>, Raw>(RawRows());
  }
  static void TearDownTestSuite() {
    delete build_;
    delete raw_;
  }
  static size_t Find(int vehicle, int frame) {
    for (size_t i = 0; i < build_->dataset.size(); ++i) {
      if (build_->dataset.pieces[i].vehicle_id == vehicle &&
          build_->dataset.pieces[i].frame == frame)
        return i;
    }
    ADD_FAILURE() << "no piece for vehicle " << vehicle << " at frame " << frame;
    return 0;
  }
  static DatasetBuild* build_;
  static std::map<std::pair<int, int>, Raw>* raw_;
};
DatasetBuild* SharedChunkPiecesTest::build_ = nullptr;
std::map<std::pair<int, int>, Raw>* SharedChunkPiecesTest::raw_ = nullptr;

// Funnel and counts measured by an independent Python reading of the chunk (docs/DATASET.md).
TEST_F(SharedChunkPiecesTest, FunnelAndSelection) {
  SKIP_WITHOUT_CHUNK();
  EXPECT_EQ(build_->report.funnel.passed,
            (std::array<int64_t, kFunnelSteps>{149, 106, 15, 15, 13, 9}));
  std::vector<std::pair<int32_t, int32_t>> egos;
  for (const EgoSummary& e : build_->report.sources[0].egos)
    egos.push_back({e.vehicle_id, e.lane_change_frame});
  EXPECT_EQ(egos, (std::vector<std::pair<int32_t, int32_t>>{{40, 274},
                                                            {51, 384},
                                                            {56, 335},
                                                            {64, 377},
                                                            {76, 501},
                                                            {79, 522},
                                                            {124, 467},
                                                            {200, 623},
                                                            {217, 701}}));
  EXPECT_EQ(build_->dataset.size(), 1424u);
  for (const PieceInfo& p : build_->dataset.pieces) EXPECT_LE(p.frame, 540);
}

// Every piece's tensors are the raw rows of its slot vehicles, minus the ego's position at t.
TEST_F(SharedChunkPiecesTest, EveryPieceMatchesTheRawRows) {
  SKIP_WITHOUT_CHUNK();
  const Dataset& d = build_->dataset;
  for (size_t i = 0; i < d.size(); ++i) {
    const PieceInfo& p = d.pieces[i];
    const Raw& ego = raw_->at({p.vehicle_id, p.frame});
    for (int s = 0; s < kSlots; ++s) {
      for (int k = 0; k < kHistoryPoints; ++k) {
        const Raw& r = raw_->at({p.neighbour_ids[s], p.frame - 30 + 2 * k});
        ASSERT_EQ(d.scene(i)[SceneIndex(s, k, 0)], static_cast<float>(r.x - ego.x));
        ASSERT_EQ(d.scene(i)[SceneIndex(s, k, 1)], static_cast<float>(r.y - ego.y));
      }
    }
    for (int k = 0; k < kFuturePoints; ++k) {
      const Raw& r = raw_->at({p.vehicle_id, p.frame + 5 * (k + 1)});
      ASSERT_EQ(d.future(i)[FutureIndex(k, 0)], static_cast<float>(r.x - ego.x));
      ASSERT_EQ(d.future(i)[FutureIndex(k, 1)], static_cast<float>(r.y - ego.y));
    }
  }
}

// Slots by hand from the raw rows (vehicle, frame, Local_X, Local_Y, Lane_ID as in the file).
TEST_F(SharedChunkPiecesTest, HandCheckedPieces) {
  SKIP_WITHOUT_CHUNK();
  const Dataset& d = build_->dataset;
  // Ego 64 at its lane change, frame 377: (23.240, 985.215) in lane 2.
  size_t i = Find(64, 377);
  EXPECT_THAT(d.pieces[i].neighbour_ids,
              ::testing::ElementsAre(72, 59, 56, 71, 64, 49, 76, 67, 57));
  // Slot 1 (72) at frame 347: (7.252, 747.439).
  EXPECT_NEAR(d.scene(i)[SceneIndex(0, 0, 0)], -15.988, 1e-4);
  EXPECT_NEAR(d.scene(i)[SceneIndex(0, 0, 1)], -237.776, 1e-4);
  // Slot 6 (49) at frame 377: (22.202, 1162.869).
  EXPECT_NEAR(d.scene(i)[SceneIndex(5, 15, 0)], -1.038, 1e-4);
  EXPECT_NEAR(d.scene(i)[SceneIndex(5, 15, 1)], 177.654, 1e-4);
  // Slot 9 (57) at frame 347: (28.216, 896.420).
  EXPECT_NEAR(d.scene(i)[SceneIndex(8, 0, 0)], 4.976, 1e-4);
  EXPECT_NEAR(d.scene(i)[SceneIndex(8, 0, 1)], -88.795, 1e-4);
  // The ego at frame 427: (19.470, 1254.439).
  EXPECT_NEAR(d.future(i)[FutureIndex(9, 0)], -3.770, 1e-4);
  EXPECT_NEAR(d.future(i)[FutureIndex(9, 1)], 269.224, 1e-4);
  EXPECT_EQ(d.scene(i)[SceneIndex(kEgoSlot, 15, 0)], 0);
  EXPECT_EQ(d.scene(i)[SceneIndex(kEgoSlot, 15, 1)], 0);

  // Ego 40 at frame 200, before its change, in lane 4 (42.026, 458.882): its left lane is 3
  // and its right lane 5, outside the ego lane set but a lane for neighbours all the same.
  i = Find(40, 200);
  EXPECT_THAT(d.pieces[i].neighbour_ids,
              ::testing::ElementsAre(49, 47, 20, 51, 40, 34, 48, 35, 31));
  EXPECT_NEAR(d.scene(i)[SceneIndex(0, 0, 0)], -14.245, 1e-4);  // 49 at 170: (27.781, 149.494)
  EXPECT_NEAR(d.scene(i)[SceneIndex(0, 0, 1)], -309.388, 1e-4);
  EXPECT_NEAR(d.scene(i)[SceneIndex(8, 15, 0)], 11.721, 1e-4);  // 31 at 200: (53.747, 551.669)
  EXPECT_NEAR(d.scene(i)[SceneIndex(8, 15, 1)], 92.787, 1e-4);
  EXPECT_NEAR(d.future(i)[FutureIndex(9, 0)], -2.705, 1e-4);  // 40 at 250: (39.321, 653.133)
  EXPECT_NEAR(d.future(i)[FutureIndex(9, 1)], 194.251, 1e-4);
}

// The neighbours of every piece, by brute force over the raw rows of its frame.
TEST_F(SharedChunkPiecesTest, NeighboursMatchABruteForceSearch) {
  SKIP_WITHOUT_CHUNK();
  std::map<int, std::vector<std::pair<int, Raw>>> by_frame;
  for (const auto& [key, r] : *raw_) by_frame[key.second].push_back({key.first, r});
  for (const PieceInfo& p : build_->dataset.pieces) {
    const auto& frame = by_frame[p.frame];
    const Raw ego = raw_->at({p.vehicle_id, p.frame});
    auto nearest_in = [&](int lane, double y, int self, int direction) {
      // direction 0: smallest |Δy|; +1: closest ahead; −1: closest behind.
      int best = -1;
      double best_d = 1e18;
      for (const auto& [id, r] : frame) {
        if (r.lane != lane || id == self) continue;
        const double dy = r.y - y;
        if (direction != 0 && dy * direction <= 0) continue;
        const double dist = std::abs(dy);
        if (dist < best_d || (dist == best_d && id < best)) best = id, best_d = dist;
      }
      return best;
    };
    EXPECT_EQ(p.neighbour_ids[5], nearest_in(ego.lane, ego.y, p.vehicle_id, +1));
    EXPECT_EQ(p.neighbour_ids[3], nearest_in(ego.lane, ego.y, p.vehicle_id, -1));
    for (int row : {0, 2}) {
      const int lane = ego.lane + (row == 0 ? -1 : 1);
      const int n = nearest_in(lane, ego.y, -1, 0);
      EXPECT_EQ(p.neighbour_ids[row * 3 + 1], n);
      const double ny = raw_->at({n, p.frame}).y;
      EXPECT_EQ(p.neighbour_ids[row * 3 + 2], nearest_in(lane, ny, n, +1));
      EXPECT_EQ(p.neighbour_ids[row * 3], nearest_in(lane, ny, n, -1));
    }
  }
}

TEST_F(SharedChunkPiecesTest, NeighbourModesAgreeOnThisChunk) {
  SKIP_WITHOUT_CHUNK();
  // The chunk's Preceding/Following columns agree with the geometric search at every
  // candidate that reaches it (checked independently: docs/DATASET.md).
  EXPECT_GT(build_->report.pieces.compared, 1000);
  EXPECT_EQ(build_->report.pieces.any_slot_differs, 0);
}

}  // namespace
}  // namespace trajpred
