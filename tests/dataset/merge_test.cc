#include "model/dataset/merge.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "model/core/scene_layout.h"
#include "model/dataset/provenance.h"

namespace trajpred {
namespace {

// `n` pieces of vehicles first_vehicle…, every second one on the test side, each with its own
// scene values and an ego driving `speed_ms` (the first piece) up by 1 m/s per piece.
Dataset Pieces(int n, int32_t first_vehicle, double speed_ms, std::vector<DatasetSource> sources) {
  Dataset d;
  d.sources = std::move(sources);
  for (int i = 0; i < n; ++i) {
    PieceInfo p;
    p.vehicle_id = first_vehicle + i;
    p.frame = 100 + i;
    p.split = i % 2 ? Split::kTest : Split::kTrain;
    p.source = static_cast<uint32_t>(i % d.sources.size());
    d.pieces.push_back(p);
    std::vector<float> scene(kSceneFloats, static_cast<float>(first_vehicle + i));
    scene[SceneIndex(kEgoSlot, kHistoryPoints - 1, 0)] = 0;
    scene[SceneIndex(kEgoSlot, kHistoryPoints - 1, 1)] = 0;
    scene[SceneIndex(kEgoSlot, kHistoryPoints - 2, 0)] = 0;
    scene[SceneIndex(kEgoSlot, kHistoryPoints - 2, 1)] =
        static_cast<float>(-(speed_ms + i) * kHistoryStepSeconds / kMetresPerFoot);
    d.scenes.insert(d.scenes.end(), scene.begin(), scene.end());
    d.futures.insert(d.futures.end(), kFutureFloats, static_cast<float>(-(first_vehicle + i)));
  }
  return d;
}

// Slot masks and lanes go with their pieces: a complete input and one with empty slots merge
// into a dataset with masks, the complete pieces' all present.
TEST(MergeDatasetsTest, KeepsSlotMasksAndLanes) {
  Dataset complete = Pieces(3, 10, 5, {{"x.csv", "sha-x"}});
  Dataset masked = Pieces(4, 20, 5, {{"y.csv", "sha-y"}});
  for (int i = 0; i < 4; ++i) {
    masked.pieces[i].slots = static_cast<SlotMask>(kAllSlots & ~SlotBit(i));
    masked.pieces[i].lane = 1 + i;
  }
  const Dataset merged = MergeDatasets({{"c.tpds", &complete}, {"m.tpds", &masked}}, {});
  const std::vector<SlotMask> masks = SlotMasksOf(merged);
  ASSERT_EQ(masks.size(), 7u);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(masks[i], kAllSlots) << i;
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(masks[3 + i], masked.pieces[i].slots) << i;
    EXPECT_EQ(merged.pieces[3 + i].lane, 1 + i) << i;
  }
  EXPECT_TRUE(SlotMasksOf(MergeDatasets({{"c.tpds", &complete}}, {})).empty());
}

TEST(MergeDatasetsTest, ConcatenatesRenumbersSourcesAndRecordsTheInputs) {
  Dataset a = Pieces(3, 10, 5, {{"x.csv", "sha-x"}, {"y.csv", "sha-y"}});
  a.options = {{"egos", "all"}, {"seed", "1"}};
  // y again under another name, a source without SHA-256 known by its path, and x.
  Dataset b = Pieces(4, 20, 5, {{"y-again.csv", "sha-y"}, {"z.csv", ""}, {"x.csv", "sha-x"}});
  b.options = {{"egos", "lane-change"}};
  const Dataset merged = MergeDatasets({{"a.tpds", &a}, {"b.tpds", &b}}, {});

  ASSERT_EQ(merged.size(), 7u);
  ASSERT_EQ(merged.sources.size(), 3u);
  EXPECT_EQ(merged.sources[0].path, "x.csv");
  EXPECT_EQ(merged.sources[1].path, "y.csv");
  EXPECT_EQ(merged.sources[2].path, "z.csv");
  const uint32_t want_source[] = {0, 1, 0, /* b: */ 1, 2, 0, 1};
  for (size_t i = 0; i < merged.size(); ++i) {
    const Dataset& input = i < 3 ? a : b;
    const size_t j = i < 3 ? i : i - 3;
    EXPECT_EQ(merged.pieces[i].vehicle_id, input.pieces[j].vehicle_id) << i;
    EXPECT_EQ(merged.pieces[i].split, input.pieces[j].split) << i;
    EXPECT_EQ(merged.pieces[i].source, want_source[i]) << i;
    EXPECT_EQ(merged.scene(i)[0], input.scene(j)[0]) << i;
    EXPECT_EQ(merged.future(i)[0], input.future(j)[0]) << i;
  }
  EXPECT_EQ(merged.options, (std::map<std::string, std::string>{
                                {"builder", "trajpred merge"},
                                {"inputs", "a.tpds,b.tpds"},
                                {"inputs_pieces_sha256", DatasetSha256(a) + "," + DatasetSha256(b)},
                                {"input1.egos", "all"},
                                {"input1.seed", "1"},
                                {"input2.egos", "lane-change"}}));
}

TEST(MergeDatasetsTest, SpeedBandKeepsThePiecesInIt) {
  // Egos at 5, 6, 7, 8, 9 m/s, then 20, 21, 22.
  const Dataset a = Pieces(5, 1, 5, {{"x.csv", "sha-x"}});
  const Dataset b = Pieces(3, 50, 20, {{"z.csv", "sha-z"}});
  const Dataset merged =
      MergeDatasets({{"a.tpds", &a}, {"b.tpds", &b}}, {.speed = SpeedBand{7.5, 20.5}});
  ASSERT_EQ(merged.size(), 3u);
  EXPECT_EQ(merged.pieces[0].vehicle_id, 4);
  EXPECT_EQ(merged.pieces[1].vehicle_id, 5);
  EXPECT_EQ(merged.pieces[2].vehicle_id, 50);
  EXPECT_EQ(merged.pieces[2].source, 1u);
  EXPECT_EQ(merged.scene(2)[0], 50.0f);
  EXPECT_EQ(merged.futures.size(), 3 * kFutureFloats);
  EXPECT_EQ(merged.options.at("speed_m_s"), "7.5-20.5");
  // Every source stays listed, though no piece of it is left.
  const Dataset slow =
      MergeDatasets({{"a.tpds", &a}, {"b.tpds", &b}}, {.speed = SpeedBand{0, 5.5}});
  EXPECT_EQ(slow.size(), 1u);
  EXPECT_EQ(slow.sources.size(), 2u);
}

}  // namespace
}  // namespace trajpred
