// The neighbour channel of the vehicle folds closed: every training slot that holds a test ego
// is emptied (mask bit and scene values), nothing else changes.
#include "model/training/test_vehicle_masking.h"

#include <algorithm>
#include <vector>

#include "gtest/gtest.h"
#include "model/core/scene_layout.h"
#include "model/training/synthetic_dataset.h"

namespace trajpred {
namespace {

// Six egos (ids 1–6) whose pieces hold the other egos as neighbours: slot s of a piece of ego
// v holds ego 1 + (v + s) % 6, except the ego slot; piece 0 of source 1 instead, so that a test
// ego's id in another recording is not masked.
Dataset Ring() {
  Dataset d = SyntheticDataset(60, 5, 0, 6);
  for (size_t i = 0; i < d.size(); ++i) {
    PieceInfo& p = d.pieces[i];
    for (int s = 0; s < kSlots; ++s) {
      if (s != kEgoSlot) p.neighbour_ids[s] = 1 + (p.vehicle_id + s) % 6;
    }
    p.neighbour_ids[0] = kNoNeighbourId;
  }
  d.sources.push_back({"other", ""});
  d.pieces[0].source = 1;
  return d;
}

TEST(TestVehicleMaskingTest, EmptiesExactlyTheSlotsOfTestEgos) {
  Dataset d = Ring();
  const Dataset before = d;
  std::vector<size_t> train, test;
  for (size_t i = 0; i < d.size(); ++i) {
    (d.pieces[i].vehicle_id == 2 && d.pieces[i].source == 0 ? test : train).push_back(i);
  }
  std::vector<SlotMask> masks;  // every slot present
  const MaskedTestVehicles counts = EmptyTestVehicleSlots(d, masks, train, test);
  ASSERT_EQ(masks.size(), d.size());
  size_t emptied = 0, touched = 0;
  for (size_t i = 0; i < d.size(); ++i) {
    const PieceInfo& p = d.pieces[i];
    const bool is_train = std::find(train.begin(), train.end(), i) != train.end();
    bool lost = false;
    for (int s = 0; s < kSlots; ++s) {
      const bool masked = is_train && p.source == 0 && s != kEgoSlot && p.neighbour_ids[s] == 2;
      EXPECT_EQ(SlotPresent(masks[i], s), !masked) << "piece " << i << " slot " << s;
      for (int k = 0; k < kHistoryPoints * kCoords; ++k) {
        const size_t at = i * kSceneFloats + SceneIndex(s, 0, 0) + k;
        EXPECT_EQ(d.scenes[at], masked ? 0.0f : before.scenes[at]);
      }
      emptied += masked;
      lost |= masked;
    }
    touched += lost;
    EXPECT_EQ(p.slots, masks[i]);
  }
  EXPECT_GT(emptied, 0u);
  EXPECT_EQ(counts.slots_emptied, emptied);
  EXPECT_EQ(counts.pieces_touched, touched);
  EXPECT_EQ(d.futures, before.futures);
}

TEST(TestVehicleMaskingTest, AnEmptySlotStaysEmptyAndIsNotCounted) {
  Dataset d = Ring();
  std::vector<size_t> train = {6}, test = {1};  // piece 6 is ego 1's; piece 1 ego 2's
  ASSERT_EQ(d.pieces[6].vehicle_id, 1);
  ASSERT_EQ(d.pieces[1].vehicle_id, 2);
  std::vector<SlotMask> masks(d.size(), kAllSlots);
  // Ego 1's slot s holds ego 2 where (1 + s) % 6 == 1: slot 6.
  masks[6] = static_cast<SlotMask>(kAllSlots & ~SlotBit(6));
  const MaskedTestVehicles counts = EmptyTestVehicleSlots(d, masks, train, test);
  EXPECT_EQ(counts.slots_emptied, 0u);
  EXPECT_EQ(counts.pieces_touched, 0u);
  EXPECT_EQ(masks[6], static_cast<SlotMask>(kAllSlots & ~SlotBit(6)));
}

}  // namespace
}  // namespace trajpred
