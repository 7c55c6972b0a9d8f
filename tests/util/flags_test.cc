#include "util/flags.h"

#include <cstdint>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/time/time.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

ABSL_FLAG(int32_t, test_count, 3, "how many");
ABSL_FLAG(bool, test_verbose, false, "talk more");
ABSL_FLAG(absl::Duration, test_wait, absl::Seconds(1), "how long");
ABSL_FLAG(std::vector<std::string>, test_models, {}, "NAME=PATH list");
ABSL_FLAG(std::string, test_other, "", "a flag of the other command");

namespace trajpred {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

// Runs `words` (after the program name) through RunCommand with two commands; returns the exit
// code and what the first command received.
struct Outcome {
  int code = -1;
  bool ran = false;
  std::vector<std::string> args;
};

Outcome RunWords(std::vector<std::string> words) {
  absl::SetFlag(&FLAGS_test_count, 3);
  absl::SetFlag(&FLAGS_test_verbose, false);
  absl::SetFlag(&FLAGS_test_wait, absl::Seconds(1));
  absl::SetFlag(&FLAGS_test_models, {});
  words.insert(words.begin(), "prog");
  std::vector<char*> argv;
  for (std::string& w : words) argv.push_back(w.data());
  Outcome outcome;
  const std::vector<Command> commands = {
      {"first",
       "the first",
       "usage: prog first [flags]",
       {"test_count", "test_verbose", "test_wait", "test_models"},
       [&](const std::vector<std::string>& args) {
         outcome.ran = true;
         outcome.args = args;
         return 0;
       }},
      {"second",
       "the second",
       "usage: prog second",
       {"test_other"},
       [](const std::vector<std::string>&) { return 0; }},
  };
  outcome.code =
      RunCommand(static_cast<int>(argv.size()), argv.data(), "prog", "prog: tests", commands);
  return outcome;
}

TEST(RunCommand, ParsesTypedValuesInBothSpellingsAndKeepsPositionals) {
  Outcome o = RunWords({"first", "--test_count", "7", "in.csv", "--test_verbose",
                        "--test_wait=250ms", "--test_models=a=x.st,b=y.st", "--", "--literal"});
  ASSERT_EQ(o.code, 0);
  EXPECT_TRUE(o.ran);
  EXPECT_THAT(o.args, ElementsAre("in.csv", "--literal"));
  EXPECT_EQ(absl::GetFlag(FLAGS_test_count), 7);
  EXPECT_TRUE(absl::GetFlag(FLAGS_test_verbose));
  EXPECT_EQ(absl::GetFlag(FLAGS_test_wait), absl::Milliseconds(250));
  EXPECT_THAT(absl::GetFlag(FLAGS_test_models), ElementsAre("a=x.st", "b=y.st"));
}

TEST(RunCommand, UsageErrorsNameTheFlagAndRunNothing) {
  const std::vector<std::vector<std::string>> bad = {
      {"first", "--test_count=2147483648"},                              // int32 overflow
      {"first", "--test_count=abc"},        {"first", "--test_wait=5"},  // a duration needs a unit
      {"first", "--test_other=x"},                                       // the other command's flag
      {"first", "--no_such_flag"},          {"first", "--test_count"},   // no value
      {"first", "--notest_verbose=true"},   {"third"},
  };
  for (const auto& words : bad) {
    testing::internal::CaptureStderr();
    Outcome o = RunWords(words);
    const std::string err = testing::internal::GetCapturedStderr();
    EXPECT_EQ(o.code, 2) << words.back();
    EXPECT_FALSE(o.ran) << words.back();
    EXPECT_FALSE(err.empty()) << words.back();
  }
  testing::internal::CaptureStderr();
  RunWords({"first", "--test_other=x"});
  EXPECT_THAT(testing::internal::GetCapturedStderr(),
              HasSubstr("--test_other is not a flag of `prog first`"));
  testing::internal::CaptureStderr();
  RunWords({"first", "--test_count=2147483648"});
  EXPECT_THAT(testing::internal::GetCapturedStderr(), HasSubstr("--test_count=2147483648"));
}

TEST(RunCommand, HelpListsExactlyTheCommandsFlags) {
  testing::internal::CaptureStdout();
  Outcome o = RunWords({"first", "--help"});
  const std::string out = testing::internal::GetCapturedStdout();
  EXPECT_EQ(o.code, 0);
  EXPECT_FALSE(o.ran);
  EXPECT_THAT(out, HasSubstr("usage: prog first [flags]"));
  EXPECT_THAT(out, HasSubstr("--test_count (default: 3)"));
  EXPECT_THAT(out, HasSubstr("how many"));
  EXPECT_THAT(out, HasSubstr("--test_wait (default: 1s)"));
  EXPECT_THAT(out, ::testing::Not(HasSubstr("test_other")));

  testing::internal::CaptureStdout();
  EXPECT_EQ(RunWords({"--help"}).code, 0);
  const std::string list = testing::internal::GetCapturedStdout();
  EXPECT_THAT(list, HasSubstr("first"));
  EXPECT_THAT(list, HasSubstr("the second"));
}

TEST(ParseFlagsOrExit, ExitsTwoNamingABadFlagAndZeroAfterHelpOrVersion) {
  auto parse = [](std::vector<std::string> words) {
    words.insert(words.begin(), "prog");
    std::vector<char*> argv;
    for (std::string& w : words) argv.push_back(w.data());
    ParseFlagsOrExit(static_cast<int>(argv.size()), argv.data(), "prog", "usage: prog [flags]");
    std::exit(42);  // parsed: the caller goes on
  };
  EXPECT_EXIT(parse({"--test_count=99999999999"}), ::testing::ExitedWithCode(2),
              "--test_count=99999999999");
  EXPECT_EXIT(parse({"--bogus"}), ::testing::ExitedWithCode(2), "unknown flag --bogus");
  EXPECT_EXIT(parse({"--help"}), ::testing::ExitedWithCode(0), "");
  EXPECT_EXIT(parse({"--version"}), ::testing::ExitedWithCode(0), "");
  EXPECT_EXIT(parse({"--test_count=5", "x"}), ::testing::ExitedWithCode(42), "");
}

}  // namespace
}  // namespace trajpred
