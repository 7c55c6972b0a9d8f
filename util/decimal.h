// Decimal text of a double that reads back as the same double, for records that a later run
// rebuilds a command line from (a weights file's training options, a dataset's options).
#ifndef TRAJPRED_UTIL_DECIMAL_H_
#define TRAJPRED_UTIL_DECIMAL_H_

#include <cstdlib>
#include <string>

#include "absl/strings/str_format.h"

namespace trajpred {

// The shortest "%.Ng" text, N from 6 up, that strtod reads back as `v` exactly: "%g" itself
// whenever that is exact (0.001, 0.3, 1), more digits only when it is not (0.0012345678 rather
// than "%g"'s 0.00123457, which is another learning rate).
inline std::string ExactDecimal(double v) {
  std::string text;
  for (int digits = 6; digits <= 17; ++digits) {
    text = absl::StrFormat("%.*g", digits, v);
    if (std::strtod(text.c_str(), nullptr) == v) break;
  }
  return text;
}

}  // namespace trajpred

#endif  // TRAJPRED_UTIL_DECIMAL_H_
