#include "client/replay_rmse.h"

#include <cstdint>
#include <limits>
#include <vector>

#include "gtest/gtest.h"
#include "model/core/scene_layout.h"
#include "tests/client/replay_traffic.h"

namespace trajpred::client {
namespace {

namespace v1 = trajpred::v1;

std::vector<double> Values(const v1::VehiclePrediction& p, double dy = 0) {
  std::vector<double> xy;
  for (const v1::Point& point : p.future().points()) {
    xy.push_back(point.x());
    xy.push_back(point.y() + dy);
  }
  return xy;
}

TEST(HorizonRmseTest, CountsOnlyPredictionsWhoseFutureIsRecorded) {
  const TrackFile file = testing::StraightRoad(3, 4, 199);
  const Recording& rec = file.recordings.at(0);
  HorizonRmse rmse;
  EXPECT_EQ(rmse.Row("model"), "| model | 0 | nan | nan | nan | nan | nan |");
  // 2 m ahead of where vehicle 6 is at every horizon.
  EXPECT_TRUE(rmse.Add(rec, 6, 100, Values(testing::RecordedFuture(rec, 6, 100), 2)));
  const std::vector<double> exact = Values(testing::RecordedFuture(rec, 6, 149));
  EXPECT_TRUE(rmse.Add(rec, 6, 149, exact));
  EXPECT_FALSE(rmse.Add(rec, 6, 150, exact)) << "frame 200 is not recorded";
  EXPECT_FALSE(rmse.Add(rec, 99, 100, exact)) << "no vehicle 99";
  EXPECT_FALSE(rmse.Add(rec, 6, 100, std::vector<double>(exact.begin(), exact.end() - 2)));
  EXPECT_FALSE(rmse.Add(rec, int64_t{6} + (int64_t{1} << 32), 100, exact));
  EXPECT_FALSE(rmse.Add(rec, 6, int64_t{100} + (int64_t{1} << 32), exact));
  EXPECT_FALSE(rmse.Add(rec, 6, std::numeric_limits<int32_t>::max(), exact));
  EXPECT_EQ(rmse.n(), 2);
  // sqrt((4 + 0) / 2) at every horizon.
  EXPECT_EQ(rmse.Row("model"), "| model | 2 | 1.4142 | 1.4142 | 1.4142 | 1.4142 | 1.4142 |");
}

// Pieces are ego-centred feet; the table is in metres.
TEST(HorizonRmseTest, APiecesFutureIsScoredInMetres) {
  std::vector<float> truth(kFutureFloats);
  std::vector<float> future(kFutureFloats);
  for (int k = 0; k < kFuturePoints; ++k) {
    truth[FutureIndex(k, 1)] = 20.0f * (k + 1);
    future[FutureIndex(k, 1)] = 20.0f * (k + 1) + 10.0f * (k + 1);  // 10 ft per point behind
  }
  HorizonRmse rmse;
  rmse.AddPiece(future.data(), truth.data());
  // Horizons 1–5 s are points 2, 4, …, 10: 20, 40, … 100 ft off.
  EXPECT_EQ(rmse.Row("offline"),
            "| offline | 1 | 6.0960 | 12.1920 | 18.2880 | 24.3840 | 30.4800 |");
}

}  // namespace
}  // namespace trajpred::client
