#include "model/tracks/frame_index.h"

#include <gtest/gtest.h>

#include <vector>

#include "tests/tracks/synthetic_traffic.h"

namespace trajpred {
namespace {

using testing::SyntheticVehicle;

TEST(FrameIndexTest, ListsTheVehiclesOfEachFrame) {
  std::vector<SyntheticVehicle> vs = {testing::Straight(9, 1, 0, 5, 10),
                                      testing::Straight(4, 2, 0, 8, 20)};
  TrackFile file = testing::ParseOrDie(testing::Render(vs, {}));
  FrameIndex frames(file.recordings[0]);
  EXPECT_EQ(frames.at(4).size(), 0u);
  EXPECT_EQ(frames.at(5).size(), 1u);
  ASSERT_EQ(frames.at(9).size(), 2u);
  EXPECT_EQ(frames.at(9)[0].id, 4);
  EXPECT_EQ(frames.at(9)[1].id, 9);
  EXPECT_EQ(frames.Find(9, 9), 1);
  EXPECT_EQ(frames.Find(15, 9), -1);
  EXPECT_EQ(frames.track(9, 1).vehicle_id, 9);
  EXPECT_EQ(frames.at(21).size(), 0u);
  EXPECT_EQ(frames.at(-100).size(), 0u);
}

}  // namespace
}  // namespace trajpred
