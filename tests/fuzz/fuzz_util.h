// Helpers the fuzz targets share: an invariant check that stops the run with a message (libFuzzer
// then saves the input), and an in-memory file for readers that take a path.
#ifndef TRAJPRED_TESTS_FUZZ_FUZZ_UTIL_H_
#define TRAJPRED_TESTS_FUZZ_FUZZ_UTIL_H_

#include <sys/mman.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"

// A broken invariant is a finding like a sanitizer report: print it and abort.
#define FUZZ_CHECK(condition, ...)                                                               \
  do {                                                                                           \
    if (!(condition)) {                                                                          \
      std::fprintf(stderr, "%s:%d: FUZZ_CHECK(%s) failed: %s\n", __FILE__, __LINE__, #condition, \
                   absl::StrCat(__VA_ARGS__).c_str());                                           \
      std::abort();                                                                              \
    }                                                                                            \
  } while (0)

namespace trajpred::fuzz {

inline absl::string_view AsBytes(const uint8_t* data, size_t size) {
  return absl::string_view(reinterpret_cast<const char*>(data), size);
}

// A memfd: a regular file that lives in memory, so that each input costs no disk write and
// leaves nothing behind. path() opens the same file afresh.
class MemFile {
 public:
  MemFile() : fd_(memfd_create("trajpred-fuzz", MFD_CLOEXEC)) {
    FUZZ_CHECK(fd_ >= 0, "memfd_create failed");
  }
  ~MemFile() { close(fd_); }
  MemFile(const MemFile&) = delete;
  MemFile& operator=(const MemFile&) = delete;

  void Write(absl::string_view bytes) {
    FUZZ_CHECK(ftruncate(fd_, 0) == 0, "ftruncate failed");
    size_t done = 0;
    while (done < bytes.size()) {
      const ssize_t n = pwrite(fd_, bytes.data() + done, bytes.size() - done, done);
      FUZZ_CHECK(n > 0, "pwrite failed");
      done += static_cast<size_t>(n);
    }
  }
  std::string path() const { return absl::StrCat("/proc/self/fd/", fd_); }

 private:
  int fd_;
};

}  // namespace trajpred::fuzz

#endif  // TRAJPRED_TESTS_FUZZ_FUZZ_UTIL_H_
