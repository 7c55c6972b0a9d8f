#include "server/listen_address.h"

#include <netdb.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"

namespace trajpred::server {
namespace {

struct HostPort {
  std::string host;  // without the brackets of an IPv6 address
  std::string port;
};

bool Split(absl::string_view address, HostPort* out) {
  const size_t colon = address.rfind(':');
  if (colon == absl::string_view::npos) return false;
  absl::string_view host = address.substr(0, colon);
  const absl::string_view port = address.substr(colon + 1);
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']') {
    host = host.substr(1, host.size() - 2);
  } else if (host.find(':') != absl::string_view::npos) {
    return false;  // an IPv6 address needs its brackets
  }
  if (host.empty() || port.empty() || port.size() > 5) return false;
  for (char c : port) {
    if (!absl::ascii_isdigit(static_cast<unsigned char>(c))) return false;
  }
  int number = 0;
  if (!absl::SimpleAtoi(port, &number) || number > 65535) return false;
  out->host = std::string(host);
  out->port = std::string(port);
  return true;
}

constexpr absl::string_view kUnixPrefix = "unix:";

std::string Lowered(std::string why) {
  if (!why.empty()) why[0] = absl::ascii_tolower(static_cast<unsigned char>(why[0]));
  return why;
}

std::string WhyCannotListenUnix(const std::string& path) {
  struct stat st;
  if (stat(path.c_str(), &st) == 0) {
    if (!S_ISSOCK(st.st_mode)) return "the path exists and is not a socket";
    const int fd = socket(AF_UNIX, SOCK_STREAM, 0);
    if (fd < 0) return Lowered(std::strerror(errno));
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::memcpy(addr.sun_path, path.data(), path.size());
    const bool answered = connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) == 0;
    close(fd);
    // A socket file nobody answers on is left over from a server that died; gRPC replaces it.
    return answered ? "address already in use (a server answers on that socket)" : "";
  }
  const size_t slash = path.rfind('/');
  const std::string dir =
      slash == std::string::npos ? "." : path.substr(0, std::max<size_t>(slash, 1));
  if (access(dir.c_str(), W_OK | X_OK) != 0) {
    return absl::StrCat("directory ", dir, ": ", Lowered(std::strerror(errno)));
  }
  return "";
}

}  // namespace

bool IsUnixAddress(absl::string_view address) { return absl::StartsWith(address, kUnixPrefix); }

absl::Status CheckListenAddress(absl::string_view option, absl::string_view address, bool unix_ok) {
  if (unix_ok && IsUnixAddress(address)) {
    const absl::string_view path = address.substr(kUnixPrefix.size());
    if (path.empty() || path.size() >= sizeof(sockaddr_un{}.sun_path)) {
      return absl::InvalidArgumentError(absl::StrCat(
          option, " unix:PATH needs a PATH of 1 to ", sizeof(sockaddr_un{}.sun_path) - 1,
          " bytes, got ", path.size(), " in '", address, "'"));
    }
    return absl::OkStatus();
  }
  HostPort parts;
  if (!Split(address, &parts)) {
    return absl::InvalidArgumentError(
        absl::StrCat(option,
                     " must be HOST:PORT with PORT in 0-65535 (e.g. 127.0.0.1:50051, "
                     "[::]:50051), got '",
                     address, "'"));
  }
  return absl::OkStatus();
}

std::string WhyCannotListen(absl::string_view address) {
  if (IsUnixAddress(address)) {
    return WhyCannotListenUnix(std::string(address.substr(kUnixPrefix.size())));
  }
  HostPort parts;
  if (!Split(address, &parts)) return "not HOST:PORT";
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE | AI_NUMERICSERV;
  addrinfo* found = nullptr;
  if (const int error = getaddrinfo(parts.host.c_str(), parts.port.c_str(), &hints, &found);
      error != 0) {
    return absl::StrCat("cannot resolve ", parts.host, ": ", gai_strerror(error));
  }
  std::string why;
  const int fd = socket(found->ai_family, found->ai_socktype, found->ai_protocol);
  if (fd < 0) {
    why = std::strerror(errno);
  } else {
    // As the servers themselves bind: a socket in TIME_WAIT does not count as taken.
    const int one = 1;
    setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    if (bind(fd, found->ai_addr, found->ai_addrlen) != 0) why = std::strerror(errno);
    close(fd);
  }
  freeaddrinfo(found);
  return Lowered(why);
}

}  // namespace trajpred::server
