#include "bench/soak_tally.h"

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace trajpred::soak {

std::string CodeName(grpc::StatusCode code) {
  // gRPC's codes are absl's, number for number.
  return absl::StatusCodeToString(static_cast<absl::StatusCode>(code));
}

bool IsAllowed(grpc::StatusCode code, const CallContext& context) {
  switch (code) {
    case grpc::StatusCode::OK:
    case grpc::StatusCode::RESOURCE_EXHAUSTED:
      return true;
    case grpc::StatusCode::UNAVAILABLE:
      return context.draining;
    case grpc::StatusCode::CANCELLED:
      return context.cancelled_by_us;
    default:
      return false;
  }
}

void Tally::Record(absl::string_view kind, grpc::StatusCode code, const CallContext& context,
                   absl::string_view message) {
  const bool allowed = IsAllowed(code, context);
  std::lock_guard<std::mutex> lock(mu_);
  int64_t& count = counts_[{std::string(kind), static_cast<int>(code)}];
  count++;
  if (allowed) return;
  failures_++;
  // The first of each kind and code: the rest of a run of the same failure adds nothing.
  if (count == 1) {
    Keep(absl::StrCat(kind, ": ", CodeName(code), context.draining ? " (during the drain)" : "",
                      ": ", message));
  }
}

void Tally::Fail(absl::string_view kind, std::string message) {
  std::lock_guard<std::mutex> lock(mu_);
  failures_++;
  Keep(absl::StrCat(kind, ": ", message));
}

void Tally::Keep(std::string failure) {
  if (kept_.size() < kMaxKeptFailures) kept_.push_back(std::move(failure));
}

std::map<std::pair<std::string, int>, int64_t> Tally::counts() const {
  std::lock_guard<std::mutex> lock(mu_);
  return counts_;
}

std::vector<std::string> Tally::kept_failures() const {
  std::lock_guard<std::mutex> lock(mu_);
  return kept_;
}

}  // namespace trajpred::soak
