// Recorded traffic for the replay library's tests: a straight road read by the NGSIM reader, and
// streamed predictions made from its own future, so that their RMSE is known.
#ifndef TRAJPRED_TESTS_CLIENT_REPLAY_TRAFFIC_H_
#define TRAJPRED_TESTS_CLIENT_REPLAY_TRAFFIC_H_

#include <cstdint>
#include <string>

#include "model/tracks/ngsim_reader.h"
#include "trajpred/v1/stream.pb.h"

namespace trajpred::testing {

// The text of a period CSV: lanes 1 … `lanes`, each with `per_lane` vehicles 50 ft apart at
// 4 ft/frame over frames 0 … last_frame; vehicle k of lane L has id 1 + per_lane·(L − 1) + k.
std::string StraightRoadCsv(int lanes, int per_lane, int32_t last_frame);

// StraightRoadCsv, read.
TrackFile StraightRoad(int lanes, int per_lane, int32_t last_frame);

// A streamed prediction for `vehicle` at `frame`: point k at the vehicle's recorded position
// 0.5·k s later (metres, as replay sends positions) plus (dx, dy) metres, neighbour4 the vehicle
// and the other slots empty. The recording must hold the vehicle 5 s after `frame`.
trajpred::v1::VehiclePrediction RecordedFuture(const Recording& recording, int32_t vehicle,
                                               int32_t frame, double dx = 0, double dy = 0);

}  // namespace trajpred::testing

#endif  // TRAJPRED_TESTS_CLIENT_REPLAY_TRAFFIC_H_
