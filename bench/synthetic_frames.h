// The synthetic frames of `stream_bench --scale`: a 10 Hz feed (frame k at k · 0.1 s) of
// `vehicles` on 8 lanes, 20 m apart, at 25 m/s with a little lateral sway, typed or packed.
#ifndef TRAJPRED_BENCH_SYNTHETIC_FRAMES_H_
#define TRAJPRED_BENCH_SYNTHETIC_FRAMES_H_

#include <cstdint>

#include "trajpred/v1/stream.pb.h"

namespace trajpred {

inline constexpr int64_t kScaleFrameUs = 100'000;

trajpred::v1::StreamRequest SyntheticFrame(int64_t frame_id, int vehicles, bool packed);

}  // namespace trajpred

#endif  // TRAJPRED_BENCH_SYNTHETIC_FRAMES_H_
