// One line per server event on stderr: `2026-12-13T02:00:00.123Z event key=value …` or, with
// JSON on, `{"ts":"…","event":"…","key":"value",…}`. Thread-safe; lines never interleave.
#ifndef TRAJPRED_SERVER_EVENT_LOG_H_
#define TRAJPRED_SERVER_EVENT_LOG_H_

#include <string>
#include <utility>
#include <vector>

#include "absl/strings/string_view.h"

namespace trajpred::server {

using LogFields = std::vector<std::pair<std::string, std::string>>;

void SetLogJson(bool json);
void LogEvent(absl::string_view event, const LogFields& fields = {});

}  // namespace trajpred::server

#endif  // TRAJPRED_SERVER_EVENT_LOG_H_
