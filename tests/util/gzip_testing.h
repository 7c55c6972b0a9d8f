// Gzip for the tests of every reader that inflates (util/gzip.h): one member of `bytes`, zlib's
// default level; several members are made by joining results, as `cat` does.
#ifndef TRAJPRED_TESTS_UTIL_GZIP_TESTING_H_
#define TRAJPRED_TESTS_UTIL_GZIP_TESTING_H_

#include <string>

namespace trajpred::testing {

std::string Gzip(const std::string& bytes);

}  // namespace trajpred::testing

#endif  // TRAJPRED_TESTS_UTIL_GZIP_TESTING_H_
