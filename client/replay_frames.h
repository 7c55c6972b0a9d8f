// An NGSIM recording as a traffic-management centre would stream it to SceneStream: one
// SceneFrame per NGSIM frame, every vehicle of the frame with its lane and position converted
// from feet to metres, time_us = Frame_ID × 100 ms (NGSIM's 10 Hz).
#ifndef TRAJPRED_CLIENT_REPLAY_FRAMES_H_
#define TRAJPRED_CLIENT_REPLAY_FRAMES_H_

#include <cstdint>

#include "model/tracks/frame_index.h"
#include "trajpred/v1/stream.pb.h"

namespace trajpred::client {

inline constexpr int64_t kNgsimFrameUs = 100'000;

// The frame `frame` of `frames` (empty outside the recording); with `packed`, its vehicles in
// packed_vehicles instead of vehicles (the same values).
trajpred::v1::SceneFrame NgsimSceneFrame(const FrameIndex& frames, int32_t frame,
                                         bool packed = false);
// The same frame with only the vehicles whose y, in metres, lies in [y_from, y_to]: a section's
// (client/replay_sections.h).
trajpred::v1::SceneFrame NgsimSceneFrame(const FrameIndex& frames, int32_t frame, bool packed,
                                         double y_from, double y_to);

}  // namespace trajpred::client

#endif  // TRAJPRED_CLIENT_REPLAY_FRAMES_H_
