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
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/time/time.h"
#include "util/version.h"

namespace trajpred {
namespace {

// Abseil's own flags, handled by absl::ParseCommandLine. The value-taking ones may be given as
// "--name value".
const absl::flat_hash_set<absl::string_view>& AbseilValueFlags() {
  static const auto* const kFlags = new absl::flat_hash_set<absl::string_view>{
      "flagfile", "fromenv", "tryfromenv", "undefok", "helpon", "helpmatch"};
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

struct Checked {
  bool help = false;
  std::vector<char*> argv;  // what absl::ParseCommandLine gets
};

// Checks every flag of argv[first..argc): known, of this command (when `allowed` is set), and
// with a value that parses. Returns the error message, or nullopt.
std::optional<std::string> Check(int argc, char** argv, int first,
                                 const absl::flat_hash_set<std::string>* allowed,
                                 absl::string_view who, Checked* out) {
  out->argv.push_back(argv[0]);
  // Abseil keeps the last of a repeated flag; for a list that silently drops entries.
  absl::flat_hash_set<absl::string_view> lists_seen;
  for (int i = first; i < argc; ++i) {
    out->argv.push_back(argv[i]);
    absl::string_view arg = argv[i];
    if (arg == "--") {
      for (++i; i < argc; ++i) out->argv.push_back(argv[i]);
      break;
    }
    if (arg.size() < 2 || arg[0] != '-') continue;  // a positional argument
    arg.remove_prefix(arg[1] == '-' ? 2 : 1);
    std::vector<absl::string_view> parts = absl::StrSplit(arg, absl::MaxSplits('=', 1));
    absl::string_view name = parts[0];
    std::optional<absl::string_view> value;
    if (parts.size() == 2) value = parts[1];
    if (name == "help" || name == "h" || name == "helpshort") {
      out->help = true;
      out->argv.pop_back();
      continue;
    }
    if (AbseilSwitches().contains(name)) continue;
    if (AbseilValueFlags().contains(name)) {
      if (!value && i + 1 < argc) out->argv.push_back(argv[++i]);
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
      return absl::StrCat("unknown flag --", name, " (", who, " --help lists the flags)");
    }
    if (allowed != nullptr && !allowed->contains(flag->Name())) {
      return absl::StrCat("--", flag->Name(), " is not a flag of `", who, "` (", who,
                          " --help lists its flags)");
    }
    if (flag->IsOfType<bool>()) {
      if (negated && value) return absl::StrCat("--", name, " takes no value");
      if (!value) continue;
    } else if (!value) {
      if (i + 1 >= argc) return absl::StrCat("--", name, " needs a value");
      out->argv.push_back(argv[++i]);
      value = out->argv.back();
    }
    if (flag->IsOfType<std::vector<std::string>>() && !lists_seen.insert(flag->Name()).second) {
      return absl::StrCat("--", flag->Name(), " is given twice: give one comma list (--",
                          flag->Name(), "=A,B)");
    }
    std::string error;
    if (!flag->ParseFrom(*value, &error)) {
      // Abseil's message does not say what a duration looks like, and a bare number of seconds
      // (the form of many older command lines) is refused.
      const char* hint =
          flag->IsOfType<absl::Duration>() ? " (a duration has a unit: 10s, 500ms, 1m30s)" : "";
      return absl::StrCat("--", flag->Name(), "=", *value, ": ", error, hint);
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

std::vector<std::string> ParseFlagsOrExit(int argc, char** argv, absl::string_view program,
                                          absl::string_view usage) {
  Configure(program, usage);
  Checked checked;
  if (std::optional<std::string> error = Check(argc, argv, 1, nullptr, program, &checked)) {
    std::exit(UsageError(program, *error));
  }
  if (checked.help) {
    std::vector<std::pair<std::string, std::string>> ours;  // (file, name)
    for (const auto& [name, flag] : absl::GetAllFlags()) {
      if (IsOurs(*flag)) ours.emplace_back(NormalizeFilename(flag->Filename()), name);
    }
    std::sort(ours.begin(), ours.end());
    std::vector<std::string> names;
    for (auto& [file, name] : ours) names.push_back(std::move(name));
    std::printf("%.*s\n\nflags:\n%s%s", static_cast<int>(usage.size()), usage.data(),
                FlagsHelp(names).c_str(), kCommonFlags);
    std::exit(0);
  }
  return ParseChecked(checked);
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
  if (std::optional<std::string> error = Check(argc, argv, 2, &allowed, who, &checked)) {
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
