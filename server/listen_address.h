// The listening addresses trajpred-server takes (HOST:PORT, and for gRPC unix:PATH), checked
// before anything binds, and the reason a bind failed, for the servers (gRPC, civetweb) that do
// not say.
#ifndef TRAJPRED_SERVER_LISTEN_ADDRESS_H_
#define TRAJPRED_SERVER_LISTEN_ADDRESS_H_

#include <string>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"

namespace trajpred::server {

// OK when `address` is HOST:PORT: HOST a name, an IPv4 address or a bracketed IPv6 address
// ("[::]"), PORT a decimal number in 0–65535 (0: a free port); or, when `unix_ok`, unix:PATH, a
// Unix domain socket whose PATH fits a sockaddr_un. InvalidArgument naming `option` (e.g.
// "--address") and the address otherwise.
absl::Status CheckListenAddress(absl::string_view option, absl::string_view address,
                                bool unix_ok = false);

// True for a unix:PATH address.
bool IsUnixAddress(absl::string_view address);

// Why a listening socket on `address` (already checked) cannot be bound right now, e.g. "address
// already in use", found by trying; empty when it can be. A unix:PATH is in use when a server
// answers a connection there: gRPC would otherwise replace that server's socket file with its
// own, unnoticed by either.
std::string WhyCannotListen(absl::string_view address);

}  // namespace trajpred::server

#endif  // TRAJPRED_SERVER_LISTEN_ADDRESS_H_
