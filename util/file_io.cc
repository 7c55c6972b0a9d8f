#include "util/file_io.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <utility>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace trajpred {

namespace {

// A descriptor open for blocking reads of a regular file, and its size.
absl::StatusOr<std::pair<int, int64_t>> OpenRegularFile(const std::string& path) {
  // O_NONBLOCK: opening a FIFO for reading would otherwise wait for a writer, forever.
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) {
    const int err = errno;
    const std::string message = absl::StrCat("cannot open '", path, "': ", std::strerror(err));
    return err == ENOENT ? absl::NotFoundError(message) : absl::PermissionDeniedError(message);
  }
  struct stat st;
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    return absl::DataLossError(absl::StrCat("'", path, "' is not a regular file"));
  }
  const int flags = ::fcntl(fd, F_GETFL);
  if (flags < 0 || ::fcntl(fd, F_SETFL, flags & ~O_NONBLOCK) != 0) {
    const int err = errno;
    ::close(fd);
    return absl::DataLossError(absl::StrCat("cannot read '", path, "': ", std::strerror(err)));
  }
  return std::make_pair(fd, static_cast<int64_t>(st.st_size));
}

}  // namespace

absl::StatusOr<std::string> ReadFileBytes(const std::string& path, int64_t max_bytes) {
  absl::StatusOr<std::pair<int, int64_t>> opened = OpenRegularFile(path);
  if (!opened.ok()) return opened.status();
  const int fd = opened->first;
  const int64_t size = opened->second;
  const uint64_t limit = static_cast<uint64_t>(std::max<int64_t>(max_bytes, 0));
  auto too_large = [&](const std::string& what) {
    ::close(fd);
    return absl::ResourceExhaustedError(
        absl::StrCat("'", path, "' ", what, " the limit of ", limit, " bytes"));
  };
  if (static_cast<uint64_t>(size) > limit) {
    return too_large(absl::StrCat("is ", size, " bytes, more than"));
  }
  std::string bytes(static_cast<size_t>(size), '\0');
  size_t done = 0;
  while (true) {
    if (done == bytes.size()) {
      // The file grew: read on, but never hold more than one byte past the limit.
      if (done > limit) return too_large("grew while being read past");
      bytes.resize(static_cast<size_t>(std::min<uint64_t>(done + (1 << 16), limit + 1)));
    }
    const ssize_t n = ::read(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const int err = errno;
      ::close(fd);
      return absl::DataLossError(absl::StrCat("error reading '", path, "': ", std::strerror(err)));
    }
    if (n == 0) break;
    done += static_cast<size_t>(n);
  }
  ::close(fd);
  bytes.resize(done);
  return bytes;
}

absl::Status ReadFileInChunks(const std::string& path, size_t chunk_bytes,
                              const std::function<absl::Status(absl::string_view)>& consume) {
  absl::StatusOr<std::pair<int, int64_t>> opened = OpenRegularFile(path);
  if (!opened.ok()) return opened.status();
  const int fd = opened->first;
  std::string buffer(std::max<size_t>(chunk_bytes, 1), '\0');
  absl::Status status;
  while (status.ok()) {
    const ssize_t n = ::read(fd, buffer.data(), buffer.size());
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      status =
          absl::DataLossError(absl::StrCat("error reading '", path, "': ", std::strerror(errno)));
      break;
    }
    if (n == 0) break;
    status = consume(absl::string_view(buffer.data(), static_cast<size_t>(n)));
  }
  ::close(fd);
  return status;
}

absl::Status WriteFileAtomically(const std::string& path, absl::string_view bytes) {
  const std::string temp = absl::StrCat(path, ".tmp.", ::getpid());
  {
    std::ofstream out(temp, std::ios::binary | std::ios::trunc);
    if (!out) {
      return absl::PermissionDeniedError(
          absl::StrCat("cannot write '", temp, "': ", std::strerror(errno)));
    }
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.flush();
    if (!out) {
      std::remove(temp.c_str());
      return absl::DataLossError(absl::StrCat("error writing '", temp, "'"));
    }
  }
  if (std::rename(temp.c_str(), path.c_str()) != 0) {
    const std::string message =
        absl::StrCat("cannot rename '", temp, "' to '", path, "': ", std::strerror(errno));
    std::remove(temp.c_str());
    return absl::PermissionDeniedError(message);
  }
  return absl::OkStatus();
}

}  // namespace trajpred
