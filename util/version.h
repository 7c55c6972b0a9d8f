// What this build is: the project's version and the git commit it was built from, compiled in
// so that every binary's --version and the trainer's provenance name the exact source.
#ifndef TRAJPRED_UTIL_VERSION_H_
#define TRAJPRED_UTIL_VERSION_H_

#include <string>

#include "absl/strings/string_view.h"

namespace trajpred {

// The project's version, e.g. "0.1.0".
absl::string_view ProjectVersion();

// The commit's 40 hex digits, followed by "-dirty" when tracked files differed from it at build
// time; "unknown" when the source was not a git checkout (pass -DTRAJPRED_GIT_COMMIT=... then).
absl::string_view GitCommit();

// "PROGRAM 0.1.0 (commit 1a2b…)", the --version line.
std::string VersionLine(absl::string_view program);

}  // namespace trajpred

#endif  // TRAJPRED_UTIL_VERSION_H_
