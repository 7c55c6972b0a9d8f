#include "util/gzip.h"

#include <zlib.h>

#include <algorithm>
#include <limits>

#include "absl/strings/str_cat.h"

namespace trajpred {

struct GzipInflater::Zlib {
  z_stream stream{};
  bool initialised = false;
  char piece[kPieceBytes];
};

bool IsGzip(absl::string_view bytes) {
  return bytes.size() >= 2 && static_cast<unsigned char>(bytes[0]) == 0x1f &&
         static_cast<unsigned char>(bytes[1]) == 0x8b;
}

GzipInflater::GzipInflater(std::string name, int64_t max_output_bytes)
    : name_(std::move(name)),
      max_output_bytes_(static_cast<uint64_t>(std::max<int64_t>(max_output_bytes, 0))),
      zlib_(std::make_unique<Zlib>()) {
  // 16 + MAX_WBITS: gzip framing (header and trailer checked), the largest window.
  if (inflateInit2(&zlib_->stream, 16 + MAX_WBITS) != Z_OK) {
    status_ = absl::InternalError("zlib inflateInit2 failed");
  } else {
    zlib_->initialised = true;
  }
}

GzipInflater::~GzipInflater() {
  if (zlib_->initialised) inflateEnd(&zlib_->stream);
}

absl::Status GzipInflater::Feed(absl::string_view input,
                                absl::FunctionRef<absl::Status(absl::string_view)> sink) {
  z_stream& zs = zlib_->stream;
  while (status_.ok()) {
    if (zs.avail_in == 0 && !input.empty()) {
      const size_t n = std::min<size_t>(input.size(), std::numeric_limits<uInt>::max());
      zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(input.data()));
      zs.avail_in = static_cast<uInt>(n);
      input.remove_prefix(n);
    }
    if (member_done_) {
      if (zs.avail_in == 0) break;
      // Another member follows the one that ended (or trailing bytes, which fail as corrupt).
      if (inflateReset(&zs) != Z_OK) {
        status_ = absl::InternalError("zlib inflateReset failed");
        break;
      }
      member_done_ = false;
    }
    zs.next_out = reinterpret_cast<Bytef*>(zlib_->piece);
    zs.avail_out = static_cast<uInt>(kPieceBytes);
    const int rc = inflate(&zs, Z_NO_FLUSH);
    if (rc != Z_OK && rc != Z_STREAM_END && rc != Z_BUF_ERROR) {
      status_ = absl::InvalidArgumentError(absl::StrCat(
          name_, ": corrupt gzip data (", zs.msg != nullptr ? zs.msg : "zlib error", ")"));
      break;
    }
    const size_t produced = kPieceBytes - zs.avail_out;
    output_bytes_ += produced;
    if (output_bytes_ > max_output_bytes_) {
      status_ = absl::ResourceExhaustedError(absl::StrCat(
          name_, ": gzip data inflates to more than the limit of ", max_output_bytes_, " bytes"));
      break;
    }
    if (produced > 0) status_ = sink(absl::string_view(zlib_->piece, produced));
    if (rc == Z_STREAM_END) {
      member_done_ = true;
      continue;
    }
    // Room left in the piece: inflate has used all the input it was given.
    if (zs.avail_out != 0 && zs.avail_in == 0 && input.empty()) break;
  }
  return status_;
}

absl::Status GzipInflater::Finish() const {
  if (!status_.ok()) return status_;
  if (!member_done_)
    return absl::InvalidArgumentError(absl::StrCat(name_, ": gzip data is truncated"));
  return absl::OkStatus();
}

absl::StatusOr<std::string> Gunzip(absl::string_view name, absl::string_view gz,
                                   int64_t max_bytes) {
  const size_t limit = static_cast<size_t>(std::max<int64_t>(max_bytes, 0));
  // The gzip trailer holds the size mod 2^32 of the (last) member: a good first guess.
  size_t guess = gz.size() * 4;
  if (gz.size() >= 18) {
    const auto* t = reinterpret_cast<const unsigned char*>(gz.data() + gz.size() - 4);
    const size_t isize = t[0] | t[1] << 8 | t[2] << 16 | static_cast<size_t>(t[3]) << 24;
    if (isize > guess && isize < gz.size() * size_t{1032}) guess = isize;
  }
  std::string out;
  out.reserve(std::min(guess, limit));
  GzipInflater inflater(std::string(name), max_bytes);
  absl::Status status = inflater.Feed(gz, [&](absl::string_view piece) {
    // The inflater refuses output beyond the limit before it gets here, so capping the growth
    // at the limit bounds what is held.
    if (out.size() + piece.size() > out.capacity()) {
      out.reserve(std::min(std::max(out.capacity() * 2, out.size() + piece.size()), limit));
    }
    out.append(piece.data(), piece.size());
    return absl::OkStatus();
  });
  if (status.ok()) status = inflater.Finish();
  if (!status.ok()) return status;
  return out;
}

}  // namespace trajpred
