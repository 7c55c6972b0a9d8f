// `trajpred COMMAND [flags]`: the offline tool of the trajpred pipeline.
#include <cstdio>
#include <cstring>

#include "absl/strings/string_view.h"
#include "train/commands.h"

namespace {

struct Command {
  const char* name;
  const char* summary;
  int (*run)(int argc, char** argv, int first);
};

constexpr Command kCommands[] = {
    {"predict", "predict one scene (an example scene or a JSON file) with a model file",
     trajpred::PredictCommand},
    {"dataset", "build a dataset of pieces from NGSIM files (docs/MODEL.md), with a JSON report",
     trajpred::DatasetCommand},
    {"train", "train one architecture on a dataset file and write its weights",
     trajpred::TrainCommand},
    {"evaluate", "RMSE table (1-5 s, by lane-change phase) of weights files and the baseline",
     trajpred::EvaluateCommand},
    {"plot", "figures (SVG) of a lane change: histories, truth, each model's prediction",
     trajpred::PlotCommand},
};

void PrintUsage() {
  std::printf("usage: trajpred COMMAND [flags]   (trajpred COMMAND --help for its flags)\n\n");
  for (const Command& c : kCommands) std::printf("  %-10s %s\n", c.name, c.summary);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || std::strcmp(argv[1], "--help") == 0 || std::strcmp(argv[1], "help") == 0) {
    PrintUsage();
    return argc < 2 ? 2 : 0;
  }
  for (const Command& c : kCommands) {
    if (absl::string_view(argv[1]) == c.name) return c.run(argc, argv, 2);
  }
  std::fprintf(stderr, "trajpred: unknown command '%s'\n\n", argv[1]);
  PrintUsage();
  return 2;
}
