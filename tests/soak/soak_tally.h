// The soak's call rule and its count of outcomes. A call passes when it succeeds or ends with a
// documented overload code: RESOURCE_EXHAUSTED at any time, UNAVAILABLE only once the soak has
// sent SIGTERM (the drain), CANCELLED only for a call the soak cancelled itself. Anything else —
// DEADLINE_EXCEEDED included — fails the soak.
#ifndef TRAJPRED_TESTS_SOAK_SOAK_TALLY_H_
#define TRAJPRED_TESTS_SOAK_SOAK_TALLY_H_

#include <atomic>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/string_view.h"
#include "grpcpp/grpcpp.h"

namespace trajpred::soak {

// When a call ended, as far as the rule cares.
struct CallContext {
  bool draining = false;         // SIGTERM had been sent
  bool cancelled_by_us = false;  // the soak cancelled the call on purpose
};

// "RESOURCE_EXHAUSTED" for gRPC's code 8.
std::string CodeName(grpc::StatusCode code);

// Whether a call that ended with `code` in `context` is allowed.
bool IsAllowed(grpc::StatusCode code, const CallContext& context);

// Outcomes by kind of call ("Predict", "StreamScene frame", …) and status code. Thread-safe.
class Tally {
 public:
  // Counts one outcome; a disallowed one is a failure, kept with `message` for the report when
  // it is the first of its kind and code (at most kMaxKeptFailures are kept in all).
  void Record(absl::string_view kind, grpc::StatusCode code, const CallContext& context,
              absl::string_view message = "");
  // A failure that is not a status code (e.g. an answer from weights that were never valid).
  void Fail(absl::string_view kind, std::string message);
  // Calls the soak did not cancel that ended CANCELLED after SIGTERM are held back rather than
  // failed: gRPC 1.51 cancels a call still arriving on a new connection when the listener
  // closes, before any handler sees it. Given the server's drain log line ("drained
  // calls_started=N calls_finished=N calls_cut=0 …"), they are accepted when every call a
  // handler saw finished and none was cut, and failed otherwise (also without the line).
  void SettleDrainCancels(absl::string_view server_log);
  int64_t drain_cancels() const;

  std::map<std::pair<std::string, int>, int64_t> counts() const;
  int64_t failures() const { return failures_.load(); }
  std::vector<std::string> kept_failures() const;

  static constexpr size_t kMaxKeptFailures = 20;

 private:
  void Keep(std::string failure);  // under mu_

  mutable std::mutex mu_;
  std::map<std::pair<std::string, int>, int64_t> counts_;
  std::vector<std::string> kept_;
  std::atomic<int64_t> failures_{0};
  int64_t drain_cancels_ = 0;  // under mu_
  std::string first_drain_cancel_;
};

}  // namespace trajpred::soak

#endif  // TRAJPRED_TESTS_SOAK_SOAK_TALLY_H_
