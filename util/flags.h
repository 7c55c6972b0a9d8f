// Command lines of every trajpred binary, on Abseil flags (ABSL_FLAG in the file that uses the
// flag, read with absl::GetFlag).
//
// Both entry points check the whole command line before Abseil parses it, so that every mistake
// is a usage error (exit 2) naming the flag: an unknown flag, a value that does not parse as the
// flag's type (an int32 flag refuses 2147483648), a flag of another subcommand. --help (or -h)
// prints the usage text and the flags this binary or subcommand takes, with their defaults, and
// exits 0; --version prints "PROGRAM VERSION (commit …)" and exits 0; --helpfull lists every
// flag linked in. --flagfile=FILE[,FILE…] holds one --name=value per line (blank and '#' lines
// skipped), at most kMaxFlagfileBytes in all; its flags take the place of the --flagfile and get
// every check above, and a flagfile naming another (or --fromenv) is a usage error. --fromenv=A,B
// and --tryfromenv likewise stand for --A=$FLAGS_A …. Repeated values are comma lists
// (std::vector<std::string> flags); giving such a flag twice, wherever, is a usage error, since
// Abseil would keep only the last. Range checks belong to the caller, reported with UsageError.
#ifndef TRAJPRED_UTIL_FLAGS_H_
#define TRAJPRED_UTIL_FLAGS_H_

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/types/span.h"

namespace trajpred {

// Real flagfiles are a few hundred bytes; the bound keeps a wrong path from making a binary read
// without end before it starts.
inline constexpr int64_t kMaxFlagfileBytes = 1 << 20;

// For a binary without subcommands: parses argv into the flags or exits (0 after --help or
// --version, 2 on a usage error). `usage` is the text --help prints above the flags, e.g.
// "usage: trajpred-server [flags]\nServes …". Returns the positional arguments (not argv[0]).
std::vector<std::string> ParseFlagsOrExit(int argc, char** argv, absl::string_view program,
                                          absl::string_view usage);

// For a binary whose command line another parser reads (Google Benchmark's --benchmark_*
// flags), called before that parser: if argv holds --help (or -h) or --version before any "--",
// answers it as ParseFlagsOrExit does, --help followed by what `more_help` prints (that parser's
// flags), and exits 0; otherwise returns, argv untouched.
void AnswerHelpOrVersion(int argc, char** argv, absl::string_view program, absl::string_view usage,
                         void (*more_help)() = nullptr);

// One subcommand of a binary such as `trajpred train`.
struct Command {
  std::string name;
  std::string summary;             // one line, for the binary's command list
  std::string usage;               // --help text above the flags, e.g. "usage: …"
  std::vector<std::string> flags;  // names of the flags it takes (in --help order)
  std::function<int(const std::vector<std::string>& args)> run;  // returns the exit code
};

// argv[1] chooses the command (`help`, `--help` or nothing lists them); the rest is parsed as
// ParseFlagsOrExit does, accepting only the command's own flags, and run() gets the positional
// arguments. Returns run()'s exit code, or 2 for an unknown command.
int RunCommand(int argc, char** argv, absl::string_view program, absl::string_view about,
               absl::Span<const Command> commands);

// Prints "PROGRAM: MESSAGE" to stderr and returns 2, the exit code of a usage error.
int UsageError(absl::string_view program, absl::string_view message);

// The bytes of the file that --`flag` names (a key, a certificate, a token), at most
// kMaxFlagNamedFileBytes. The error is the command line's: InvalidArgument "--FLAG: " and
// ReadFileBytes' message, which names the path (and the bound, or that it is not a regular file).
absl::StatusOr<std::string> ReadFlagFile(absl::string_view flag, const std::string& path);

// A PEM key, certificate chain or CA bundle (Debian's whole bundle is 220 KB), or a token.
inline constexpr int64_t kMaxFlagNamedFileBytes = 16 << 20;

// The help lines of the named flags ("  --name (default: …)\n      help"), in the given order.
std::string FlagsHelp(absl::Span<const std::string> names);

}  // namespace trajpred

#endif  // TRAJPRED_UTIL_FLAGS_H_
