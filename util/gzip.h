// Gzip inflation of untrusted input (zlib), streamed and bounded. Members that follow each other
// (files joined with cat) are one stream; corrupt data, or data that ends inside a member, is
// InvalidArgument naming the input; more output than the limit is ResourceExhausted naming the
// input and the limit, so that a decompression bomb cannot take all memory.
#ifndef TRAJPRED_UTIL_GZIP_H_
#define TRAJPRED_UTIL_GZIP_H_

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "absl/functional/function_ref.h"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace trajpred {

// Whether `bytes` starts with the gzip magic (1f 8b).
bool IsGzip(absl::string_view bytes);

// Inflates input fed piece by piece, handing the output on in pieces of at most kPieceBytes: a
// caller that streams holds no more than one piece of output at a time.
class GzipInflater {
 public:
  static constexpr size_t kPieceBytes = size_t{1} << 16;

  // `name` prefixes every message.
  GzipInflater(std::string name, int64_t max_output_bytes);
  ~GzipInflater();
  GzipInflater(const GzipInflater&) = delete;
  GzipInflater& operator=(const GzipInflater&) = delete;

  // Inflates the next piece of input, passing each piece of output to `sink`. The first error (of
  // the data, of the limit, or returned by `sink`) is the result of this and every later call.
  absl::Status Feed(absl::string_view input,
                    absl::FunctionRef<absl::Status(absl::string_view)> sink);
  // After the last Feed: the error so far, or InvalidArgument when the input ended inside a
  // member (or held none).
  absl::Status Finish() const;

 private:
  struct Zlib;  // the z_stream and the output piece, so that zlib.h stays out of this header

  std::string name_;
  uint64_t max_output_bytes_;
  uint64_t output_bytes_ = 0;
  bool member_done_ = false;
  absl::Status status_;
  std::unique_ptr<Zlib> zlib_;
};

// The whole of `gz` inflated. No more than max_bytes + 64 KiB is ever held.
absl::StatusOr<std::string> Gunzip(absl::string_view name, absl::string_view gz, int64_t max_bytes);

}  // namespace trajpred

#endif  // TRAJPRED_UTIL_GZIP_H_
