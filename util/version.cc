#include "util/version.h"

#include "absl/strings/str_cat.h"
#include "util/build_info.h"

namespace trajpred {

absl::string_view ProjectVersion() { return kBuildProjectVersion; }

absl::string_view GitCommit() { return kBuildGitCommit; }

std::string VersionLine(absl::string_view program) {
  return absl::StrCat(program, " ", ProjectVersion(), " (commit ", GitCommit(), ")");
}

}  // namespace trajpred
