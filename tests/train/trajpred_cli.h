// Running the `trajpred` binary from the tests of its commands: a scratch directory per test,
// the exit code, and what the command printed.
#ifndef TRAJPRED_TESTS_TRAIN_TRAJPRED_CLI_H_
#define TRAJPRED_TESTS_TRAIN_TRAJPRED_CLI_H_

#include <filesystem>
#include <string>

namespace trajpred::testing {

// A fresh, empty directory named for the running test and this process (ctest runs the tests of
// one file in parallel processes).
std::filesystem::path FreshTestDirectory();

// Runs `trajpred ARGS` (ARGS as a shell would split them) in `cwd` (the test's own working
// directory when empty), with its stdout and stderr in dir/out and dir/err. Returns the exit
// code, -1 when the command did not exit. timeout_s > 0: ended after that long (exit code 124),
// for a test of what must not block.
int RunTrajpred(const std::string& args, const std::filesystem::path& dir,
                const std::filesystem::path& cwd = {}, int timeout_s = 0);

// The file's contents; empty when it cannot be read.
std::string Slurp(const std::filesystem::path& path);

}  // namespace trajpred::testing

#endif  // TRAJPRED_TESTS_TRAIN_TRAJPRED_CLI_H_
