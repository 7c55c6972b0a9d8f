// Flagfile expansion and the command-line checks (util/flags) on arbitrary flagfiles, read
// through a path as in production (a memfd). The first byte's bit 0 also gives --fuzz_list on the
// command line, before the --flagfile. RunCommand must end in a run (0) or a usage error (2)
// naming what is wrong; whatever the checks pass, Abseil must accept too (it would exit the
// process, which libFuzzer reports); a list flag given twice, or a flagfile naming another, is
// never a run. Files naming Abseil's own help and version flags are skipped: printing and
// exiting is what those flags are for.
#include <optional>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/ascii.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "absl/time/time.h"
#include "tests/fuzz/fuzz_util.h"
#include "util/flags.h"

ABSL_FLAG(int32_t, fuzz_count, 3, "an int32");
ABSL_FLAG(bool, fuzz_switch, false, "a bool");
ABSL_FLAG(absl::Duration, fuzz_wait, absl::Seconds(1), "a duration");
ABSL_FLAG(std::vector<std::string>, fuzz_list, {}, "a list");
ABSL_FLAG(std::string, fuzz_text, "", "a string");
ABSL_FLAG(std::string, fuzz_other, "", "a flag of the other command");

namespace {

// The flag a flagfile line names, as the expansion reads it; nullopt for a blank or '#' line or
// one that is not a flag.
std::optional<std::string> LineFlag(absl::string_view line) {
  line = absl::StripLeadingAsciiWhitespace(line);
  if (line.empty() || line[0] == '#' || !absl::ConsumePrefix(&line, "-")) return std::nullopt;
  absl::ConsumePrefix(&line, "-");
  return std::string(line.substr(0, line.find('=')));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace trajpred;
  if (size == 0) return 0;
  const bool list_on_command_line = (data[0] & 1) != 0;
  const absl::string_view text = fuzz::AsBytes(data + 1, size - 1);

  int lists = list_on_command_line ? 1 : 0;
  bool generator = false;
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    const std::optional<std::string> name = LineFlag(line);
    if (!name) continue;
    for (const char* exits :
         {"helpfull", "helppackage", "version", "only_check_args", "helpon", "helpmatch"}) {
      if (*name == exits) return 0;
    }
    if (*name == "fuzz_list") ++lists;
    if (*name == "flagfile" || *name == "fromenv" || *name == "tryfromenv") generator = true;
  }

  static fuzz::MemFile* file = new fuzz::MemFile();
  file->Write(text);
  std::vector<std::string> words = {"prog", "first"};
  if (list_on_command_line) words.push_back("--fuzz_list=a");
  words.push_back("--flagfile=" + file->path());
  std::vector<char*> argv;
  for (std::string& w : words) argv.push_back(w.data());

  bool ran = false;
  const std::vector<Command> commands = {
      {"first",
       "the first",
       "usage: prog first [flags]",
       {"fuzz_count", "fuzz_switch", "fuzz_wait", "fuzz_list", "fuzz_text"},
       [&](const std::vector<std::string>& args) {
         FUZZ_CHECK(args.empty(), "a flagfile gave positional arguments: ", args.front());
         ran = true;
         return 0;
       }},
      {"second", "the second", "usage: prog second", {"fuzz_other"}, [](auto&) { return 0; }},
  };
  const int code =
      RunCommand(static_cast<int>(argv.size()), argv.data(), "prog", "prog: fuzzing", commands);
  FUZZ_CHECK(code == 0 || code == 2, "exit code ", code);
  if (lists >= 2) FUZZ_CHECK(!ran, "--fuzz_list given ", lists, " times, and the command ran");
  if (generator) FUZZ_CHECK(!ran, "a flagfile named another, and the command ran");
  return 0;
}
