// The subcommands of `trajpred`. Each takes argv from the word after the command's name and
// returns the process exit code (0 success, 1 failure, 2 usage error).
#ifndef TRAJPRED_TRAIN_COMMANDS_H_
#define TRAJPRED_TRAIN_COMMANDS_H_

namespace trajpred {

int PredictCommand(int argc, char** argv, int first);
int DatasetCommand(int argc, char** argv, int first);
int TrainCommand(int argc, char** argv, int first);
int EvaluateCommand(int argc, char** argv, int first);
int PlotCommand(int argc, char** argv, int first);

}  // namespace trajpred

#endif  // TRAJPRED_TRAIN_COMMANDS_H_
