// SHA-256 of a byte string as 64 lowercase hex digits: the version of a weights file, the identity
// of a dataset's sources.
#ifndef TRAJPRED_MODEL_WEIGHTS_SHA256_H_
#define TRAJPRED_MODEL_WEIGHTS_SHA256_H_

#include <memory>
#include <string>

#include "absl/strings/string_view.h"

namespace trajpred {

std::string Sha256Hex(absl::string_view bytes);

// The same digest over bytes given in pieces, for input that is streamed rather than held whole.
class Sha256Hasher {
 public:
  Sha256Hasher();
  ~Sha256Hasher();
  Sha256Hasher(const Sha256Hasher&) = delete;
  Sha256Hasher& operator=(const Sha256Hasher&) = delete;

  void Update(absl::string_view bytes);
  // The digest of everything given so far; the hasher is spent after it.
  std::string HexDigest();

 private:
  struct Context;
  std::unique_ptr<Context> context_;
};

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_WEIGHTS_SHA256_H_
