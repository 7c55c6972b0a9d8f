// Protobuf's own log lines, kept from flooding the server's log. Protobuf logs a line for every
// message it cannot parse because a string field is not UTF-8, so one client sending such
// messages in a loop would write megabytes a second. Installed once per process by Server::Start.
//
// A parse run inside a ProtobufLogCapture keeps protobuf's first message for the caller (which
// puts it in the call's status) and logs nothing. Anything else protobuf logs is written as a
// `protobuf_log` event, at most one a second; the line says how many were left out before it.
#ifndef TRAJPRED_SERVER_PROTOBUF_LOG_H_
#define TRAJPRED_SERVER_PROTOBUF_LOG_H_

#include <string>

namespace trajpred::server {

// Idempotent and thread-safe.
void InstallProtobufLogHandler();

// Protobuf's messages on this thread while the capture lives (protobuf logs on the thread that
// parses). Captures do not nest.
class ProtobufLogCapture {
 public:
  ProtobufLogCapture();
  ~ProtobufLogCapture();
  ProtobufLogCapture(const ProtobufLogCapture&) = delete;
  ProtobufLogCapture& operator=(const ProtobufLogCapture&) = delete;

  // Protobuf's first message since the capture began, or "".
  const std::string& first() const { return first_; }

 private:
  std::string first_;
};

}  // namespace trajpred::server

#endif  // TRAJPRED_SERVER_PROTOBUF_LOG_H_
