#include "tests/train/trajpred_cli.h"

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <iterator>

#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"

namespace trajpred::testing {

std::filesystem::path FreshTestDirectory() {
  const ::testing::TestInfo* test = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::filesystem::path dir =
      std::filesystem::path(::testing::TempDir()) /
      absl::StrCat("trajpred_", test->test_suite_name(), "_", test->name(), "_", getpid());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

int RunTrajpred(const std::string& args, const std::filesystem::path& dir,
                const std::filesystem::path& cwd, int timeout_s) {
  const std::string command =
      absl::StrCat(cwd.empty() ? "" : absl::StrCat("cd ", cwd.string(), " && "),
                   timeout_s > 0 ? absl::StrCat("timeout -k 5 ", timeout_s, " ") : "", TRAJPRED_CLI,
                   " ", args, " > ", (dir / "out").string(), " 2> ", (dir / "err").string());
  const int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string Slurp(const std::filesystem::path& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

}  // namespace trajpred::testing
