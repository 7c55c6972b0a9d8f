// The subcommands of `trajpred`, one per file, each with the names of the flags it takes, and
// how they report: "trajpred CMD: message" on stderr, exit 1 for a failure, 2 for a usage error.
#ifndef TRAJPRED_TRAIN_COMMANDS_H_
#define TRAJPRED_TRAIN_COMMANDS_H_

#include <cstdio>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"
#include "util/flags.h"

namespace trajpred {

Command PredictCommand();
Command DatasetCommand();
Command MergeCommand();
Command DatasetStatsCommand();
Command TrainCommand();
Command EvaluateCommand();
Command CrossvalCommand();
Command PlotCommand();
Command TrafficStatsCommand();

inline int CommandUsageError(absl::string_view command, absl::string_view message) {
  return UsageError(absl::StrCat("trajpred ", command), message);
}

inline int CommandFailure(absl::string_view command, absl::string_view message) {
  std::fprintf(stderr, "trajpred %.*s: %.*s\n", static_cast<int>(command.size()), command.data(),
               static_cast<int>(message.size()), message.data());
  return 1;
}

// The commands take flags only; a stray word is most often a list written with spaces.
inline bool StrayArgument(absl::string_view command, const std::vector<std::string>& args,
                          int* exit_code) {
  if (args.empty()) return false;
  *exit_code = CommandUsageError(
      command,
      absl::StrCat("unexpected argument '", args[0],
                   "' (lists are comma-separated, e.g. --weights=a.safetensors,b.safetensors)"));
  return true;
}

}  // namespace trajpred

#endif  // TRAJPRED_TRAIN_COMMANDS_H_
