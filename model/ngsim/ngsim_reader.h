// Reading NGSIM trajectory files (docs/MODEL.md) into recording periods of gap-free vehicle tracks.
//
// The three shapes users have are told apart by content, not by file name: the original
// header-less whitespace `.txt` (18 columns), per-period CSVs with a header (old or new column
// spellings), and the combined 25-column CSV with `Location` (rows of other locations are
// skipped; the rest is split into recording periods by Global_Time − 100 ms × Frame_ID, which is
// constant within one period). Gzip input (any of the shapes) is decompressed with zlib.
//
// Every problem is reported as "FILE:LINE: what": a line with the wrong number of fields, a
// field the pipeline uses that is not a number or out of range, a repeated (Vehicle_ID,
// Frame_ID), a gap inside a track, a Global_Time step that is not 100 ms between consecutive
// frames. In strict mode the first problem found is the error. Otherwise the vehicle's track is
// dropped (all its rows in this file, since a broken row may not say which period it belongs
// to), the problem is counted, and reading goes on.
#ifndef TRAJPRED_MODEL_NGSIM_NGSIM_READER_H_
#define TRAJPRED_MODEL_NGSIM_NGSIM_READER_H_

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace trajpred {

// kSumoFcd: a SUMO floating-car-data file read into the same track form (sumo_fcd_reader.h).
enum class NgsimShape { kWhitespaceText, kPeriodCsv, kCombinedCsv, kSumoFcd };
const char* NgsimShapeName(NgsimShape shape);

// One row of a track: the columns the pipeline uses. Feet, 10 Hz.
struct NgsimRow {
  int32_t vehicle_id = 0;
  int32_t frame = 0;
  int32_t lane = 0;
  int32_t preceding = 0;  // NGSIM's Preceding column; 0 when none
  int32_t following = 0;
  uint32_t line = 0;  // 1-based line in the (decompressed) file
  int64_t global_time_ms = 0;
  double x = 0;  // Local_X, lateral
  double y = 0;  // Local_Y, longitudinal
};

// A vehicle's rows in one period: frames first_frame … first_frame + size − 1, no gaps.
struct NgsimTrack {
  int32_t vehicle_id = 0;
  int32_t first_frame = 0;
  size_t begin = 0;  // index of its first row in NgsimRecording::rows
  size_t size = 0;
  int32_t last_frame() const { return first_frame + static_cast<int32_t>(size) - 1; }
  bool has_frame(int32_t f) const { return f >= first_frame && f <= last_frame(); }
};

// One recording period: tracks sorted by vehicle id, rows by (vehicle, frame).
struct NgsimRecording {
  int64_t start_time_ms = 0;  // Global_Time of frame 0
  std::vector<NgsimRow> rows;
  std::vector<NgsimTrack> tracks;

  const NgsimRow& row(const NgsimTrack& t, int32_t frame) const {
    return rows[t.begin + (frame - t.first_frame)];
  }
  // nullptr when the vehicle is not in this period.
  const NgsimTrack* FindTrack(int32_t vehicle_id) const;
};

struct NgsimReadReport {
  NgsimShape shape = NgsimShape::kWhitespaceText;
  int64_t data_lines = 0;           // non-empty lines after any header
  int64_t rows_other_location = 0;  // combined CSV rows of other locations, skipped
  int64_t rows_accepted = 0;
  int64_t rows_rejected = 0;  // rows of dropped tracks and broken rows naming no vehicle
  int64_t tracks_dropped = 0;
  std::vector<int32_t> dropped_vehicles;          // sorted
  std::map<std::string, int64_t> problem_counts;  // kind → count
  std::vector<std::string> problems;              // "FILE:LINE: what", the first kMaxProblems
};
inline constexpr size_t kMaxReportedProblems = 100;

struct NgsimReadOptions {
  bool strict = false;
  std::string location = "us-101";  // for combined CSVs; compared case-insensitively
  // Gzip input inflating to more than this is refused (a decompression bomb would otherwise
  // take all memory); above the size of any one NGSIM file.
  int64_t max_inflated_bytes = int64_t{2} << 30;
};

struct NgsimFile {
  std::string name;  // as given, used in messages
  NgsimReadReport report;
  std::vector<NgsimRecording> recordings;  // by start time
};

// `bytes` is the file's content (gzip or plain); `name` prefixes every message.
absl::StatusOr<NgsimFile> ParseNgsim(absl::string_view name, absl::string_view bytes,
                                     const NgsimReadOptions& options);

// Inflates gzip data (several members allowed); InvalidArgument on corrupt or truncated data,
// ResourceExhausted naming `name` and the limit when it inflates to more than `max_bytes` (no
// more than max_bytes + 64 KiB is ever held).
absl::StatusOr<std::string> Gunzip(absl::string_view name, absl::string_view gz, int64_t max_bytes);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_NGSIM_NGSIM_READER_H_
