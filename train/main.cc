// `trajpred COMMAND [flags]`: the offline CLI of the trajpred pipeline.
#include "train/commands.h"
#include "util/flags.h"

int main(int argc, char** argv) {
  const trajpred::Command commands[] = {
      trajpred::PredictCommand(),      trajpred::DatasetCommand(), trajpred::MergeCommand(),
      trajpred::DatasetStatsCommand(), trajpred::TrainCommand(),   trajpred::EvaluateCommand(),
      trajpred::CrossvalCommand(),     trajpred::PlotCommand(),    trajpred::TrafficStatsCommand()};
  return trajpred::RunCommand(argc, argv, "trajpred",
                              "usage: trajpred COMMAND [flags]\n"
                              "The offline CLI: NGSIM and SUMO files to datasets, mixing and "
                              "describing datasets, training, evaluation, cross-validation, "
                              "figures, one-off predictions and real against simulated traffic.",
                              commands);
}
