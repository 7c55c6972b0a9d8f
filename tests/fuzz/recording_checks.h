// The promises every reader of trajectory files makes about a recording it returns: tracks
// sorted by vehicle, contiguous and gap-free at 100 ms, every row in exactly one track.
#ifndef TRAJPRED_TESTS_FUZZ_RECORDING_CHECKS_H_
#define TRAJPRED_TESTS_FUZZ_RECORDING_CHECKS_H_

#include "model/ngsim/ngsim_reader.h"
#include "tests/fuzz/fuzz_util.h"

namespace trajpred::fuzz {

inline void CheckRecording(const NgsimRecording& rec) {
  FUZZ_CHECK(!rec.tracks.empty(), "a recording without tracks");
  size_t next_row = 0;
  for (size_t k = 0; k < rec.tracks.size(); ++k) {
    const NgsimTrack& t = rec.tracks[k];
    FUZZ_CHECK(k == 0 || rec.tracks[k - 1].vehicle_id < t.vehicle_id, "tracks not sorted");
    FUZZ_CHECK(t.begin == next_row && t.size > 0, "track ", t.vehicle_id, " is not contiguous");
    FUZZ_CHECK(t.begin + t.size <= rec.rows.size(), "track ", t.vehicle_id, " runs past the rows");
    next_row = t.begin + t.size;
    FUZZ_CHECK(rec.FindTrack(t.vehicle_id) == &t, "FindTrack misses ", t.vehicle_id);
    for (int32_t f = t.first_frame; f <= t.last_frame(); ++f) {
      const NgsimRow& r = rec.row(t, f);
      FUZZ_CHECK(r.vehicle_id == t.vehicle_id && r.frame == f, "track ", t.vehicle_id,
                 " holds a row of vehicle ", r.vehicle_id, " frame ", r.frame);
      if (f > t.first_frame) {
        FUZZ_CHECK(r.global_time_ms - rec.row(t, f - 1).global_time_ms == 100,
                   "a time step that is not 100 ms in track ", t.vehicle_id);
      }
    }
  }
  FUZZ_CHECK(next_row == rec.rows.size(), "rows that belong to no track");
}

}  // namespace trajpred::fuzz

#endif  // TRAJPRED_TESTS_FUZZ_RECORDING_CHECKS_H_
