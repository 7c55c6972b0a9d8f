// The promises every reader of trajectory files makes about what it returns: in each recording,
// tracks sorted by vehicle, contiguous and gap-free at 100 ms, every row in exactly one track; in
// the report, the rows held counted, the dropped vehicles sorted, the problem log's bounds kept.
#ifndef TRAJPRED_TESTS_FUZZ_RECORDING_CHECKS_H_
#define TRAJPRED_TESTS_FUZZ_RECORDING_CHECKS_H_

#include <algorithm>
#include <cstdint>

#include "model/tracks/track.h"
#include "tests/fuzz/fuzz_util.h"

namespace trajpred::fuzz {

inline void CheckRecording(const Recording& rec) {
  FUZZ_CHECK(!rec.tracks.empty(), "a recording without tracks");
  size_t next_row = 0;
  for (size_t k = 0; k < rec.tracks.size(); ++k) {
    const Track& t = rec.tracks[k];
    FUZZ_CHECK(k == 0 || rec.tracks[k - 1].vehicle_id < t.vehicle_id, "tracks not sorted");
    FUZZ_CHECK(t.begin == next_row && t.size > 0, "track ", t.vehicle_id, " is not contiguous");
    FUZZ_CHECK(t.begin + t.size <= rec.rows.size(), "track ", t.vehicle_id, " runs past the rows");
    next_row = t.begin + t.size;
    FUZZ_CHECK(rec.FindTrack(t.vehicle_id) == &t, "FindTrack misses ", t.vehicle_id);
    for (int32_t f = t.first_frame; f <= t.last_frame(); ++f) {
      const TrackRow& r = rec.row(t, f);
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

inline void CheckRecordings(const TrackFile& file, bool strict) {
  const TrackReadReport& report = file.report;
  int64_t rows = 0;
  for (size_t p = 0; p < file.recordings.size(); ++p) {
    CheckRecording(file.recordings[p]);
    FUZZ_CHECK(p == 0 || file.recordings[p - 1].start_time_ms < file.recordings[p].start_time_ms,
               "recordings not in start-time order");
    rows += static_cast<int64_t>(file.recordings[p].rows.size());
  }
  FUZZ_CHECK(rows == report.rows_accepted, rows, " rows held, the report says ",
             report.rows_accepted);
  FUZZ_CHECK(std::is_sorted(report.dropped_vehicles.begin(), report.dropped_vehicles.end()),
             "dropped vehicles not sorted");
  FUZZ_CHECK(report.problems.size() <= kMaxReportedProblems, "too many problems kept");
  FUZZ_CHECK(!strict || report.problems.empty(), "strict mode went on past a problem");
}

}  // namespace trajpred::fuzz

#endif  // TRAJPRED_TESTS_FUZZ_RECORDING_CHECKS_H_
