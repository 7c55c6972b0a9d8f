#include "server/protobuf_log.h"

#include <atomic>
#include <cstdint>
#include <mutex>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "google/protobuf/stubs/logging.h"
#include "server/event_log.h"
#include "server/rpc_common.h"

namespace trajpred::server {
namespace {

thread_local std::string* capture = nullptr;

std::atomic<int64_t> next_line_ns{0};
std::atomic<int64_t> left_out{0};

const char* LevelName(google::protobuf::LogLevel level) {
  switch (level) {
    case google::protobuf::LOGLEVEL_INFO:
      return "info";
    case google::protobuf::LOGLEVEL_WARNING:
      return "warning";
    case google::protobuf::LOGLEVEL_ERROR:
      return "error";
    case google::protobuf::LOGLEVEL_FATAL:
      return "fatal";
  }
  return "unknown";
}

void Handle(google::protobuf::LogLevel level, const char* filename, int line,
            const std::string& message) {
  if (capture != nullptr) {
    if (capture->empty()) *capture = message;
    return;
  }
  const int64_t now = absl::GetCurrentTimeNanos();
  int64_t next = next_line_ns.load();
  if (level != google::protobuf::LOGLEVEL_FATAL &&
      (now < next || !next_line_ns.compare_exchange_strong(next, now + 1'000'000'000))) {
    left_out.fetch_add(1);
    return;
  }
  // The message may quote what a client sent.
  LogEvent("protobuf_log", {{"level", LevelName(level)},
                            {"source", absl::StrCat(filename, ":", line)},
                            {"message", ShortenForEcho(message, 256)},
                            {"left_out_before", absl::StrCat(left_out.exchange(0))}});
}

}  // namespace

void InstallProtobufLogHandler() {
  static std::once_flag once;
  std::call_once(once, [] { google::protobuf::SetLogHandler(&Handle); });
}

ProtobufLogCapture::ProtobufLogCapture() { capture = &first_; }

ProtobufLogCapture::~ProtobufLogCapture() { capture = nullptr; }

}  // namespace trajpred::server
