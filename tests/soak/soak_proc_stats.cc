#include "tests/soak/soak_proc_stats.h"

#include <filesystem>
#include <string>

#include "absl/status/status.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "util/file_io.h"

namespace trajpred::soak {

absl::StatusOr<ProcStats> ReadProcStats(pid_t pid) {
  const std::string proc = absl::StrCat("/proc/", pid);
  // A /proc file's size reads as 0; ReadFileBytes reads on to the end all the same.
  absl::StatusOr<std::string> read = ReadFileBytes(proc + "/status", 1 << 20);
  if (!read.ok()) return read.status();
  const std::string& status = *read;
  ProcStats stats;
  bool rss = false;
  bool threads = false;
  for (absl::string_view line : absl::StrSplit(status, '\n')) {
    absl::string_view value = line;
    if (absl::ConsumePrefix(&value, "VmRSS:")) {
      value = absl::StripSuffix(absl::StripAsciiWhitespace(value), "kB");
      rss = absl::SimpleAtoi(absl::StripAsciiWhitespace(value), &stats.rss_kb);
    } else if (absl::ConsumePrefix(&value, "Threads:")) {
      threads = absl::SimpleAtoi(absl::StripAsciiWhitespace(value), &stats.threads);
    }
  }
  if (!rss || !threads) {
    return absl::InternalError(absl::StrCat(proc, "/status has no VmRSS or Threads line"));
  }
  std::error_code ec;
  for (auto it = std::filesystem::directory_iterator(proc + "/fd", ec);
       !ec && it != std::filesystem::directory_iterator(); it.increment(ec)) {
    stats.fds++;
  }
  if (ec) return absl::InternalError(absl::StrCat("cannot list ", proc, "/fd: ", ec.message()));
  return stats;
}

}  // namespace trajpred::soak
