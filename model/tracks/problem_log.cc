#include "model/tracks/problem_log.h"

#include <string>

#include "absl/strings/str_cat.h"

namespace trajpred {

absl::Status ProblemLog::Add(absl::string_view kind, uint32_t line, absl::string_view what) {
  std::string message = absl::StrCat(name_, ":", line, ": ", what);
  if (strict_) return absl::InvalidArgumentError(message);
  ++report_->problem_counts[std::string(kind)];
  if (report_->problems.size() < kMaxReportedProblems) {
    report_->problems.push_back(std::move(message));
  }
  return absl::OkStatus();
}

}  // namespace trajpred
