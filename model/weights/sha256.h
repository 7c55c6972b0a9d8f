// SHA-256 of a byte string as 64 lowercase hex digits: the version of a weights file.
#ifndef TRAJPRED_MODEL_WEIGHTS_SHA256_H_
#define TRAJPRED_MODEL_WEIGHTS_SHA256_H_

#include <string>

#include "absl/strings/string_view.h"

namespace trajpred {

std::string Sha256Hex(absl::string_view bytes);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_WEIGHTS_SHA256_H_
