#include "util/flags.h"

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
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

// A file in the test's temporary directory holding `text`; its path.
std::string WriteTemp(const std::string& name, const std::string& text) {
  const std::string path =
      (std::filesystem::path(::testing::TempDir()) / absl::StrCat("flags_", getpid(), "_", name))
          .string();
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

// The exit code and what RunWords printed to stderr.
std::pair<Outcome, std::string> RunCapturing(std::vector<std::string> words) {
  testing::internal::CaptureStderr();
  Outcome o = RunWords(std::move(words));
  return {o, testing::internal::GetCapturedStderr()};
}

TEST(Flagfile, ItsFlagsTakeItsPlaceOnTheCommandLine) {
  const std::string file =
      WriteTemp("ok",
                "# a comment\n\n  --test_count=5\n--test_models=a=x.st,b=y.st\n"
                "--test_verbose\n--test_wait=250ms");
  Outcome o = RunWords({"first", "in.csv", "--flagfile", file, "--test_count=7"});
  ASSERT_EQ(o.code, 0);
  EXPECT_THAT(o.args, ElementsAre("in.csv"));
  EXPECT_EQ(absl::GetFlag(FLAGS_test_count), 7);  // the later one, as on a command line
  EXPECT_TRUE(absl::GetFlag(FLAGS_test_verbose));
  EXPECT_EQ(absl::GetFlag(FLAGS_test_wait), absl::Milliseconds(250));
  EXPECT_THAT(absl::GetFlag(FLAGS_test_models), ElementsAre("a=x.st", "b=y.st"));
  o = RunWords({"first", "--test_count=7", "--flagfile=" + file});
  ASSERT_EQ(o.code, 0);
  EXPECT_EQ(absl::GetFlag(FLAGS_test_count), 5);
}

// Abseil read flagfiles itself, after these checks: a list flag given twice there kept only
// the last list, and a bad value or another command's flag was not named as one.
TEST(Flagfile, GetsEveryCheckOfTheCommandLineNamingTheLine) {
  const std::string twice = WriteTemp("twice", "--test_models=a=x.st\n--test_models=b=y.st\n");
  auto [o, err] = RunCapturing({"first", "--flagfile=" + twice});
  EXPECT_EQ(o.code, 2);
  EXPECT_FALSE(o.ran);
  EXPECT_THAT(err, HasSubstr(absl::StrCat("--test_models in '", twice,
                                          "' line 2 is given twice: give one comma list")));

  const std::string once = WriteTemp("once", "--test_models=a=x.st\n");
  std::tie(o, err) = RunCapturing({"first", "--flagfile=" + once, "--test_models=b=y.st"});
  EXPECT_EQ(o.code, 2);
  EXPECT_THAT(err, HasSubstr("--test_models is given twice"));
  std::tie(o, err) = RunCapturing({"first", "--flagfile=" + once + "," + once});
  EXPECT_EQ(o.code, 2);
  EXPECT_THAT(err, HasSubstr("is given twice"));

  const std::vector<std::pair<std::string, std::string>> bad = {
      {"--test_count=abc", "--test_count=abc in '"},
      {"--test_other=x", "--test_other in '"},
      {"--no_such_flag", "unknown flag --no_such_flag in '"},
      {"--test_count\n--test_verbose", "--test_count in '"},  // a line is a whole flag
      {"--undefok\n--test_models=a=x.st", "--undefok in '"},
      {"in.csv", "'in.csv' is not a flag"},
      {"--", "'--' is not a flag"},
  };
  for (const auto& [text, message] : bad) {
    std::tie(o, err) = RunCapturing({"first", "--flagfile=" + WriteTemp("bad", text)});
    EXPECT_EQ(o.code, 2) << text;
    EXPECT_FALSE(o.ran) << text;
    EXPECT_THAT(err, HasSubstr(message)) << text;
  }
}

// A flagfile that included itself grew without bound (and ignored SIGTERM meanwhile).
TEST(Flagfile, DoesNotNest) {
  const std::string self = WriteTemp("self", "");
  WriteTemp("self", "--test_verbose\n--flagfile=" + self + "\n");
  auto [o, err] = RunCapturing({"first", "--flagfile=" + self});
  EXPECT_EQ(o.code, 2);
  EXPECT_FALSE(o.ran);
  EXPECT_THAT(err, HasSubstr(absl::StrCat("'", self,
                                          "' line 2: --flagfile only on the command "
                                          "line (flagfiles do not nest")));
}

// --flagfile=/dev/zero read 2.1 GB, and then the program started.
TEST(Flagfile, OnlyARegularFileWithinTheBoundIsRead) {
  auto [o, err] = RunCapturing({"first", "--flagfile=/dev/zero"});
  EXPECT_EQ(o.code, 2);
  EXPECT_THAT(err, HasSubstr("--flagfile=/dev/zero: '/dev/zero' is not a regular file"));
  std::tie(o, err) = RunCapturing({"first", "--flagfile=" + ::testing::TempDir()});
  EXPECT_EQ(o.code, 2);
  EXPECT_THAT(err, HasSubstr("is not a regular file"));
  std::tie(o, err) = RunCapturing({"first", "--flagfile=/nonexistent/flags"});
  EXPECT_EQ(o.code, 2);
  EXPECT_THAT(err, HasSubstr("cannot open '/nonexistent/flags'"));

  const std::string comments(kMaxFlagfileBytes, '#');
  const std::string at_bound = WriteTemp("at_bound", comments);
  EXPECT_EQ(RunWords({"first", "--flagfile=" + at_bound}).code, 0);
  std::tie(o, err) = RunCapturing({"first", "--flagfile=" + WriteTemp("over", comments + "#")});
  EXPECT_EQ(o.code, 2);
  EXPECT_THAT(err, HasSubstr(absl::StrCat("the limit of ", kMaxFlagfileBytes, " bytes")));
  // The bound is on all of them together, so a list cannot repeat one file without end.
  std::tie(o, err) = RunCapturing({"first", "--flagfile=" + at_bound + "," + at_bound});
  EXPECT_EQ(o.code, 2);
  EXPECT_THAT(err, HasSubstr(absl::StrCat("flagfiles hold more than ", kMaxFlagfileBytes)));
}

TEST(Flagfile, FromenvGetsTheSameChecks) {
  ASSERT_EQ(setenv("FLAGS_test_models", "a=x.st", 1), 0);
  ASSERT_EQ(setenv("FLAGS_test_count", "9", 1), 0);
  Outcome o = RunWords({"first", "--fromenv=test_count,test_models"});
  EXPECT_EQ(o.code, 0);
  EXPECT_EQ(absl::GetFlag(FLAGS_test_count), 9);
  EXPECT_THAT(absl::GetFlag(FLAGS_test_models), ElementsAre("a=x.st"));
  auto [bad, err] = RunCapturing({"first", "--test_models=b=y.st", "--fromenv=test_models"});
  EXPECT_EQ(bad.code, 2);
  EXPECT_THAT(err, HasSubstr("--test_models from FLAGS_test_models is given twice"));
  std::tie(bad, err) = RunCapturing({"first", "--fromenv=test_wait"});
  EXPECT_EQ(bad.code, 2);
  EXPECT_THAT(err, HasSubstr("--fromenv=test_wait: FLAGS_test_wait is not set"));
  EXPECT_EQ(RunWords({"first", "--tryfromenv=test_wait"}).code, 0);
  unsetenv("FLAGS_test_models");
  unsetenv("FLAGS_test_count");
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
  const std::string twice = WriteTemp("exit_twice", "--test_models=a=x.st\n");
  EXPECT_EXIT(parse({"--flagfile=" + twice, "--test_models=b=y.st"}), ::testing::ExitedWithCode(2),
              "--test_models is given twice");
}

// For a binary whose flags another parser reads first (Google Benchmark's): --help and --version
// are answered, anything else is left to that parser, argv untouched.
void PrintMoreHelp() { std::printf("more: --benchmark_filter\n"); }

TEST(AnswerHelpOrVersion, AnswersHelpAndVersionAndLeavesEverythingElse) {
  auto answer = [](std::vector<std::string> words) {
    words.insert(words.begin(), "prog");
    std::vector<char*> argv;
    for (std::string& w : words) argv.push_back(w.data());
    AnswerHelpOrVersion(static_cast<int>(argv.size()), argv.data(), "prog",
                        "usage: prog [--benchmark_* flags]", PrintMoreHelp);
    std::fprintf(stderr, "went on with %zu words\n", words.size());
    std::exit(42);
  };
  EXPECT_EXIT(answer({"--benchmark_filter=x", "--help"}), ::testing::ExitedWithCode(0), "");
  EXPECT_EXIT(answer({"-h"}), ::testing::ExitedWithCode(0), "");
  EXPECT_EXIT(answer({"--version"}), ::testing::ExitedWithCode(0), "");
  EXPECT_EXIT(answer({"--benchmark_filter=x"}), ::testing::ExitedWithCode(42), "went on with 2");
  EXPECT_EXIT(answer({"--", "--help"}), ::testing::ExitedWithCode(42), "went on with 3");
  EXPECT_EXIT(answer({}), ::testing::ExitedWithCode(42), "went on with 1");
}

}  // namespace
}  // namespace trajpred
