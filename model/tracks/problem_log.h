// The problem policy both readers share. A problem is a row or a track the reader cannot use (a
// broken field, a repeated row, a gap), reported as "FILE:LINE: what". In strict mode the first
// problem is the error; otherwise it is counted by kind in the read report, its message is kept
// while fewer than kMaxReportedProblems are, and reading goes on (the reader drops the track of
// the vehicle it concerns).
#ifndef TRAJPRED_MODEL_TRACKS_PROBLEM_LOG_H_
#define TRAJPRED_MODEL_TRACKS_PROBLEM_LOG_H_

#include <cstdint>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"
#include "model/tracks/track.h"

namespace trajpred {

class ProblemLog {
 public:
  // `name` (the file, as given) must outlive the log; `report` receives the counts and messages.
  ProblemLog(absl::string_view name, bool strict, TrackReadReport* report)
      : name_(name), strict_(strict), report_(report) {}

  // InvalidArgument carrying the message in strict mode, otherwise OK.
  absl::Status Add(absl::string_view kind, uint32_t line, absl::string_view what);

 private:
  absl::string_view name_;
  bool strict_;
  TrackReadReport* report_;
};

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_TRACKS_PROBLEM_LOG_H_
