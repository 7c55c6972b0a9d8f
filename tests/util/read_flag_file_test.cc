// ReadFlagFile: the bytes as they are, and every failure the command line's, naming the flag and
// the path.
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <string>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "util/flags.h"

namespace trajpred {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

// A path of this test's own in the temporary directory.
std::string TempPath(const std::string& name) {
  return ::testing::TempDir() + "read_flag_file_" + std::to_string(getpid()) + "_" + name;
}

TEST(ReadFlagFileTest, GivesTheBytesAsTheyAre) {
  for (const std::string& bytes : {std::string(" token\n\0with a NUL\r\n", 20), std::string()}) {
    const std::string path = TempPath("file");
    std::ofstream(path, std::ios::binary) << bytes;
    absl::StatusOr<std::string> read = ReadFlagFile("token_file", path);
    std::remove(path.c_str());
    ASSERT_TRUE(read.ok()) << read.status();
    EXPECT_EQ(*read, bytes);
  }
}

// A missing file, and a path that is not a regular file.
TEST(ReadFlagFileTest, AFileThatCannotBeReadIsInvalidArgumentNamingTheFlagAndThePath) {
  for (const std::string& path : {TempPath("absent.pem"), ::testing::TempDir()}) {
    absl::StatusOr<std::string> read = ReadFlagFile("tls_key", path);
    EXPECT_EQ(read.status().code(), absl::StatusCode::kInvalidArgument) << path;
    EXPECT_THAT(std::string(read.status().message()), StartsWith("--tls_key: "));
    EXPECT_THAT(read.status().message(), HasSubstr(path));
  }
}

// /dev/zero was refused already (not a regular file); a regular file had no bound.
TEST(ReadFlagFileTest, AFileOverTheBoundIsRefusedNamingIt) {
  const std::string path = TempPath("big.pem");
  std::ofstream(path, std::ios::binary) << std::string(kMaxFlagNamedFileBytes + 1, '-');
  absl::StatusOr<std::string> read = ReadFlagFile("tls_ca", path);
  std::remove(path.c_str());
  EXPECT_EQ(read.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(read.status().message(),
              HasSubstr(absl::StrCat("the limit of ", kMaxFlagNamedFileBytes, " bytes")));
}

}  // namespace
}  // namespace trajpred
