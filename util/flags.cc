#include "util/flags.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <optional>

#include "absl/container/flat_hash_set.h"
#include "absl/flags/commandlineflag.h"
#include "absl/flags/parse.h"
#include "absl/flags/reflection.h"
#include "absl/flags/usage.h"
#include "absl/flags/usage_config.h"
#include "absl/status/status.h"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/time/time.h"
#include "util/file_io.h"
#include "util/version.h"

namespace trajpred {
namespace {

// Abseil's own flags, handled by absl::ParseCommandLine (but for --flagfile, --fromenv and
// --tryfromenv, which Expand replaces). The value-taking ones may be given as "--name value".
const absl::flat_hash_set<absl::string_view>& AbseilValueFlags() {
  static const auto* const kFlags =
      new absl::flat_hash_set<absl::string_view>{"undefok", "helpon", "helpmatch"};
  return *kFlags;
}
const absl::flat_hash_set<absl::string_view>& AbseilSwitches() {
  static const auto* const kFlags = new absl::flat_hash_set<absl::string_view>{
      "helpfull", "helppackage", "version", "only_check_args"};
  return *kFlags;
}

bool IsOurs(const absl::CommandLineFlag& flag) {
  return !absl::StrContains(flag.Filename(), "absl/");
}

std::string NormalizeFilename(absl::string_view path) {
  for (absl::string_view dir :
       {"/server/", "/client/", "/train/", "/util/", "/bench/", "/model/"}) {
    const size_t at = path.rfind(dir);
    if (at != absl::string_view::npos) return std::string(path.substr(at + 1));
  }
  return std::string(path);
}

void Configure(absl::string_view program, absl::string_view usage) {
  // Abseil allows one usage message per process (it is what --helpfull prints above the flags);
  // a process that parses twice (a test) keeps the first.
  static const bool kUsageSet = (absl::SetProgramUsageMessage(usage), true);
  (void)kUsageSet;
  absl::FlagsUsageConfig config;
  const std::string version = VersionLine(program);
  config.version_string = [version] { return version + "\n"; };
  config.normalize_filename = NormalizeFilename;
  absl::SetFlagsUsageConfig(config);
}

// "--name=value" or "-name=value" as (name, value); nullopt for a positional argument or "--".
struct FlagWords {
  absl::string_view name;
  std::optional<absl::string_view> value;
};
std::optional<FlagWords> SplitFlag(absl::string_view arg) {
  if (arg.size() < 2 || arg[0] != '-' || arg == "--") return std::nullopt;
  arg.remove_prefix(arg[1] == '-' ? 2 : 1);
  std::vector<absl::string_view> parts = absl::StrSplit(arg, absl::MaxSplits('=', 1));
  FlagWords words{parts[0], std::nullopt};
  if (parts.size() == 2) words.value = parts[1];
  return words;
}

// One argument as checked: the command line's, or a line of a flagfile (`line` > 0) or a
// variable of --fromenv, which `source` names.
struct Arg {
  std::string text;
  std::string source;
  int line = 0;
};

std::string Where(const Arg& arg) {
  if (arg.source.empty()) return "";
  return arg.line > 0 ? absl::StrCat(" in '", arg.source, "' line ", arg.line)
                      : absl::StrCat(" from ", arg.source);
}

// The lines of a flagfile as Abseil reads them: leading blanks dropped, blank and '#' lines
// skipped, every other line one flag. Nesting is refused, so that a file cannot include itself.
absl::Status AppendFlagfile(const std::string& path, int64_t* budget, std::vector<Arg>* out) {
  absl::StatusOr<std::string> text = ReadFileBytes(path, kMaxFlagfileBytes);
  if (!text.ok()) return text.status();
  *budget -= static_cast<int64_t>(text->size());
  if (*budget < 0) {
    return absl::ResourceExhaustedError(
        absl::StrCat("flagfiles hold more than ", kMaxFlagfileBytes, " bytes together"));
  }
  int line_number = 0;
  for (absl::string_view line : absl::StrSplit(*text, '\n')) {
    ++line_number;
    line = absl::StripLeadingAsciiWhitespace(line);
    if (line.empty() || line[0] == '#') continue;
    const std::optional<FlagWords> words = SplitFlag(line);
    const std::string where = absl::StrCat("'", path, "' line ", line_number);
    if (!words) {
      return absl::InvalidArgumentError(absl::StrCat(
          where, ": '", line.substr(0, 80), "' is not a flag (one --name=value per line)"));
    }
    if (words->name == "flagfile" || words->name == "fromenv" || words->name == "tryfromenv") {
      return absl::InvalidArgumentError(
          absl::StrCat(where, ": --", words->name,
                       " only on the command line (flagfiles do not nest; give --flagfile=A,B)"));
    }
    out->push_back({std::string(line), path, line_number});
  }
  return absl::OkStatus();
}

// argv[first..argc) with every --flagfile replaced by the flags it holds and every
// --fromenv/--tryfromenv by the variables it names, in place, so that they pass the checks of
// the command line (Abseil would read them itself, unchecked and without bound).
absl::StatusOr<std::vector<Arg>> Expand(int argc, char** argv, int first) {
  std::vector<Arg> out;
  int64_t budget = kMaxFlagfileBytes;
  for (int i = first; i < argc; ++i) {
    const absl::string_view arg = argv[i];
    if (arg == "--") {
      for (; i < argc; ++i) out.push_back({argv[i], "", 0});
      break;
    }
    const std::optional<FlagWords> words = SplitFlag(arg);
    const bool generator = words && (words->name == "flagfile" || words->name == "fromenv" ||
                                     words->name == "tryfromenv");
    if (!generator) {
      out.push_back({argv[i], "", 0});
      continue;
    }
    std::optional<absl::string_view> value = words->value;
    if (!value && i + 1 < argc) value = argv[++i];
    if (!value) {
      return absl::InvalidArgumentError(absl::StrCat("--", words->name, " needs a value"));
    }
    for (absl::string_view item : absl::StrSplit(*value, ',', absl::SkipEmpty())) {
      const std::string name(item);
      if (words->name == "flagfile") {
        if (absl::Status s = AppendFlagfile(name, &budget, &out); !s.ok()) {
          return absl::Status(s.code(), absl::StrCat("--flagfile=", name, ": ", s.message()));
        }
        continue;
      }
      const std::string variable = absl::StrCat("FLAGS_", name);
      const char* env = std::getenv(variable.c_str());
      if (env == nullptr && words->name == "fromenv") {
        return absl::InvalidArgumentError(
            absl::StrCat("--fromenv=", name, ": ", variable, " is not set"));
      }
      if (env != nullptr) out.push_back({absl::StrCat("--", name, "=", env), variable, 0});
    }
  }
  return out;
}

struct Checked {
  bool help = false;
  std::vector<Arg> args;    // argv after the program (and command) name, expanded
  std::vector<char*> argv;  // what absl::ParseCommandLine gets: pointers into `args`
};

// Checks every flag of `out->args`: known, of this command (when `allowed` is set), and with a
// value that parses. Returns the error message, or nullopt.
std::optional<std::string> Check(char* argv0, const absl::flat_hash_set<std::string>* allowed,
                                 absl::string_view who, Checked* out) {
  out->argv.push_back(argv0);
  std::vector<Arg>& args = out->args;
  // Abseil keeps the last of a repeated flag; for a list that silently drops entries.
  absl::flat_hash_set<absl::string_view> lists_seen;
  for (size_t i = 0; i < args.size(); ++i) {
    out->argv.push_back(args[i].text.data());
    if (args[i].text == "--") {
      for (++i; i < args.size(); ++i) out->argv.push_back(args[i].text.data());
      break;
    }
    const std::optional<FlagWords> words = SplitFlag(args[i].text);
    if (!words) continue;  // a positional argument
    const absl::string_view name = words->name;
    std::optional<absl::string_view> value = words->value;
    const std::string where = Where(args[i]);
    // The value of "--name value" is the next argument of the command line; a flagfile line or a
    // --fromenv variable is one whole flag.
    auto next_value = [&]() -> std::optional<absl::string_view> {
      if (!args[i].source.empty() || i + 1 >= args.size() || !args[i + 1].source.empty()) {
        return std::nullopt;
      }
      out->argv.push_back(args[++i].text.data());
      return out->argv.back();
    };
    auto needs_value = [&] {
      return absl::StrCat("--", name, where, " needs a value (--", name, "=VALUE)");
    };
    if (name == "help" || name == "h" || name == "helpshort") {
      out->help = true;
      out->argv.pop_back();
      continue;
    }
    if (AbseilSwitches().contains(name)) continue;
    if (AbseilValueFlags().contains(name)) {
      if (!value && !next_value()) return needs_value();
      continue;
    }
    absl::CommandLineFlag* flag = absl::FindCommandLineFlag(name);
    bool negated = false;
    if (flag == nullptr && absl::StartsWith(name, "no")) {
      flag = absl::FindCommandLineFlag(name.substr(2));
      negated = flag != nullptr && flag->IsOfType<bool>();
      if (!negated) flag = nullptr;
    }
    if (flag == nullptr || !IsOurs(*flag)) {
      return absl::StrCat("unknown flag --", name, where, " (", who, " --help lists the flags)");
    }
    if (allowed != nullptr && !allowed->contains(flag->Name())) {
      return absl::StrCat("--", flag->Name(), where, " is not a flag of `", who, "` (", who,
                          " --help lists its flags)");
    }
    if (flag->IsOfType<bool>()) {
      if (negated && value) return absl::StrCat("--", name, where, " takes no value");
      if (!value) continue;
    } else if (!value) {
      value = next_value();
      if (!value) return needs_value();
    }
    if (flag->IsOfType<std::vector<std::string>>() && !lists_seen.insert(flag->Name()).second) {
      return absl::StrCat("--", flag->Name(), where, " is given twice: give one comma list (--",
                          flag->Name(), "=A,B)");
    }
    std::string error;
    if (!flag->ParseFrom(*value, &error)) {
      // Abseil's message does not say what a duration looks like, and a bare number of seconds
      // (the form of many older command lines) is refused.
      const char* hint =
          flag->IsOfType<absl::Duration>() ? " (a duration has a unit: 10s, 500ms, 1m30s)" : "";
      return absl::StrCat("--", flag->Name(), "=", *value, where, ": ", error, hint);
    }
  }
  return std::nullopt;
}

std::vector<std::string> ParseChecked(Checked& checked) {
  std::vector<char*> positionals =
      absl::ParseCommandLine(static_cast<int>(checked.argv.size()), checked.argv.data());
  return std::vector<std::string>(positionals.begin() + 1, positionals.end());
}

constexpr char kCommonFlags[] =
    "\n  --version prints the version and commit; --flagfile=FILE reads flags from FILE;\n"
    "  --helpfull lists every flag linked in.\n";

// The --help of a binary without subcommands: `usage`, then every flag of ours linked in.
void PrintHelp(absl::string_view usage) {
  std::vector<std::pair<std::string, std::string>> ours;  // (file, name)
  for (const auto& [name, flag] : absl::GetAllFlags()) {
    if (IsOurs(*flag)) ours.emplace_back(NormalizeFilename(flag->Filename()), name);
  }
  std::sort(ours.begin(), ours.end());
  std::vector<std::string> names;
  for (auto& [file, name] : ours) names.push_back(std::move(name));
  std::printf("%.*s\n%s%s", static_cast<int>(usage.size()), usage.data(),
              names.empty() ? "" : absl::StrCat("\nflags:\n", FlagsHelp(names)).c_str(),
              kCommonFlags);
}

}  // namespace

std::string FlagsHelp(absl::Span<const std::string> names) {
  std::string out;
  for (const std::string& name : names) {
    const absl::CommandLineFlag* flag = absl::FindCommandLineFlag(name);
    if (flag == nullptr) continue;
    const std::string default_value = flag->DefaultValue();
    absl::StrAppend(&out, "  --", name,
                    flag->IsOfType<bool>()  ? ""
                    : default_value.empty() ? " (no default)"
                                            : absl::StrCat(" (default: ", default_value, ")"),
                    "\n      ", flag->Help(), "\n");
  }
  return out;
}

int UsageError(absl::string_view program, absl::string_view message) {
  std::fprintf(stderr, "%.*s: %.*s\n", static_cast<int>(program.size()), program.data(),
               static_cast<int>(message.size()), message.data());
  return 2;
}

absl::StatusOr<std::string> ReadFlagFile(absl::string_view flag, const std::string& path) {
  absl::StatusOr<std::string> bytes = ReadFileBytes(path, kMaxFlagNamedFileBytes);
  if (!bytes.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("--", flag, ": ", bytes.status().message()));
  }
  return bytes;
}

std::vector<std::string> ParseFlagsOrExit(int argc, char** argv, absl::string_view program,
                                          absl::string_view usage) {
  Configure(program, usage);
  Checked checked;
  absl::StatusOr<std::vector<Arg>> args = Expand(argc, argv, 1);
  if (!args.ok()) std::exit(UsageError(program, args.status().message()));
  checked.args = *std::move(args);
  if (std::optional<std::string> error = Check(argv[0], nullptr, program, &checked)) {
    std::exit(UsageError(program, *error));
  }
  if (checked.help) {
    PrintHelp(usage);
    std::exit(0);
  }
  return ParseChecked(checked);
}

void AnswerHelpOrVersion(int argc, char** argv, absl::string_view program, absl::string_view usage,
                         void (*more_help)()) {
  for (int i = 1; i < argc; ++i) {
    const absl::string_view arg = argv[i];
    if (arg == "--") return;
    if (arg == "--version") {
      std::printf("%s\n", VersionLine(program).c_str());
      std::exit(0);
    }
    if (arg == "--help" || arg == "-h") {
      PrintHelp(usage);
      if (more_help != nullptr) {
        std::printf("\n");
        more_help();
      }
      std::exit(0);
    }
  }
}

int RunCommand(int argc, char** argv, absl::string_view program, absl::string_view about,
               absl::Span<const Command> commands) {
  auto list = [&](FILE* out) {
    std::fprintf(out, "%.*s\n\ncommands (%.*s COMMAND --help for its flags):\n",
                 static_cast<int>(about.size()), about.data(), static_cast<int>(program.size()),
                 program.data());
    for (const Command& c : commands) {
      std::fprintf(out, "  %-14s %s\n", c.name.c_str(), c.summary.c_str());
    }
  };
  const absl::string_view first = argc > 1 ? absl::string_view(argv[1]) : "";
  if (first.empty() || first == "help" || first == "--help" || first == "-h") {
    list(first.empty() ? stderr : stdout);
    return first.empty() ? 2 : 0;
  }
  if (first == "--version") {
    std::printf("%s\n", VersionLine(program).c_str());
    return 0;
  }
  const auto command = std::find_if(commands.begin(), commands.end(),
                                    [&](const Command& c) { return c.name == first; });
  if (command == commands.end()) {
    UsageError(program, absl::StrCat("unknown command '", first, "'"));
    list(stderr);
    return 2;
  }
  const std::string who = absl::StrCat(program, " ", command->name);
  Configure(program, command->usage);
  const absl::flat_hash_set<std::string> allowed(command->flags.begin(), command->flags.end());
  Checked checked;
  absl::StatusOr<std::vector<Arg>> args = Expand(argc, argv, 2);
  if (!args.ok()) return UsageError(who, args.status().message());
  checked.args = *std::move(args);
  if (std::optional<std::string> error = Check(argv[0], &allowed, who, &checked)) {
    return UsageError(who, *error);
  }
  if (checked.help) {
    std::printf("%s\n\nflags:\n%s%s", command->usage.c_str(), FlagsHelp(command->flags).c_str(),
                kCommonFlags);
    return 0;
  }
  return command->run(ParseChecked(checked));
}

}  // namespace trajpred
