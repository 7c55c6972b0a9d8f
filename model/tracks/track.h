// Recorded traffic as the readers return it, whatever its source (NGSIM or SUMO FCD): per
// recording period, each vehicle's gap-free track of rows at 10 Hz, in feet, with a report of what
// was read and what was dropped.
#ifndef TRAJPRED_MODEL_TRACKS_TRACK_H_
#define TRAJPRED_MODEL_TRACKS_TRACK_H_

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace trajpred {

// How a file's tracks were written: one of NGSIM's three shapes (ngsim_reader.h) or SUMO
// floating-car data (sumo_fcd_reader.h).
enum class TrackFileShape { kNgsimText, kNgsimPeriodCsv, kNgsimCombinedCsv, kSumoFcd };
// "headerless-text", "period-csv", "combined-csv", "sumo-fcd".
const char* TrackFileShapeName(TrackFileShape shape);

// One row of a track: the columns the pipeline uses, named as NGSIM names them. Feet, 10 Hz.
struct TrackRow {
  int32_t vehicle_id = 0;
  int32_t frame = 0;
  int32_t lane = 0;
  int32_t preceding = 0;  // NGSIM's Preceding column; 0 when none or unknown
  int32_t following = 0;
  uint32_t line = 0;  // 1-based line in the (decompressed) file
  int64_t global_time_ms = 0;
  double x = 0;  // Local_X, lateral
  double y = 0;  // Local_Y, longitudinal
};

// A vehicle's rows in one period: frames first_frame … first_frame + size − 1, no gaps.
struct Track {
  int32_t vehicle_id = 0;
  int32_t first_frame = 0;
  size_t begin = 0;  // index of its first row in Recording::rows
  size_t size = 0;
  int32_t last_frame() const { return first_frame + static_cast<int32_t>(size) - 1; }
  bool has_frame(int32_t f) const { return f >= first_frame && f <= last_frame(); }
};

// One recording period: tracks sorted by vehicle id, rows by (vehicle, frame).
struct Recording {
  int64_t start_time_ms = 0;  // Global_Time of frame 0
  std::vector<TrackRow> rows;
  std::vector<Track> tracks;

  const TrackRow& row(const Track& t, int32_t frame) const {
    return rows[t.begin + (frame - t.first_frame)];
  }
  // nullptr when the vehicle is not in this period.
  const Track* FindTrack(int32_t vehicle_id) const;
};

struct TrackReadReport {
  TrackFileShape shape = TrackFileShape::kNgsimText;
  int64_t data_lines = 0;           // non-empty lines after any header (SUMO: vehicle rows)
  int64_t rows_other_location = 0;  // combined CSV rows of other locations, skipped
  int64_t rows_accepted = 0;
  int64_t rows_rejected = 0;  // rows of dropped tracks and broken rows naming no vehicle
  int64_t tracks_dropped = 0;
  std::vector<int32_t> dropped_vehicles;          // sorted
  std::map<std::string, int64_t> problem_counts;  // kind → count
  std::vector<std::string> problems;  // "FILE:LINE: what", the first kMaxReportedProblems
};
inline constexpr size_t kMaxReportedProblems = 100;

struct TrackFile {
  std::string name;    // as given, used in messages
  std::string sha256;  // of the file's bytes as stored; empty from ParseNgsim, given bytes only
  TrackReadReport report;
  std::vector<Recording> recordings;  // by start time
};

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_TRACKS_TRACK_H_
