#include "tests/soak/soak_tally.h"

#include "absl/status/status.h"
#include "absl/strings/numbers.h"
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
  if (code == grpc::StatusCode::CANCELLED && context.draining) {
    if (drain_cancels_++ == 0) first_drain_cancel_ = absl::StrCat(kind, ": ", message);
    return;
  }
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

int64_t Tally::drain_cancels() const {
  std::lock_guard<std::mutex> lock(mu_);
  return drain_cancels_;
}

void Tally::SettleDrainCancels(absl::string_view server_log) {
  std::lock_guard<std::mutex> lock(mu_);
  if (drain_cancels_ == 0) return;
  // The value after "name=" on the drain line, or -1.
  const size_t line = server_log.rfind(" drained calls_started=");
  auto field = [&](absl::string_view name) -> int64_t {
    if (line == absl::string_view::npos) return -1;
    const size_t at = server_log.find(absl::StrCat(" ", name, "="), line);
    int64_t value = -1;
    if (at == absl::string_view::npos) return -1;
    absl::string_view rest = server_log.substr(at + name.size() + 2);
    rest = rest.substr(0, rest.find_first_of(" \n"));
    return absl::SimpleAtoi(rest, &value) ? value : -1;
  };
  const int64_t started = field("calls_started"), finished = field("calls_finished"),
                cut = field("calls_cut");
  if (started >= 0 && started == finished && cut == 0) return;
  failures_++;
  Keep(absl::StrCat(drain_cancels_,
                    " calls ended CANCELLED during the drain (the first: ", first_drain_cancel_,
                    ") and the server's drain line says calls_started=", started,
                    " calls_finished=", finished, " calls_cut=", cut, " (-1: not in its log)"));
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
