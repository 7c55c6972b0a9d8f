// The pieces of `trajpred crossval`'s report: a (model, fold) run's results, their mean and
// sample standard deviation over folds, and the tables pooled over the folds by present
// neighbours and by lane (each piece is held out exactly once, so pooling is exact).
#ifndef TRAJPRED_TRAIN_CROSSVAL_TABLES_H_
#define TRAJPRED_TRAIN_CROSSVAL_TABLES_H_

#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "model/training/evaluation.h"
#include "model/training/test_vehicle_masking.h"

namespace trajpred {

inline constexpr char kBaseline[] = "constant_velocity";

struct FoldResult {
  Evaluation eval;
  std::optional<Evaluation> bf16;  // with --also_bf16
  std::optional<Rmse> extra;       // with --extra_test
  MaskedTestVehicles masked;       // with --protocol=vehicle_masked
  size_t train_pieces = 0;
  size_t validation_pieces = 0;
  int epochs_run = 0;
  int weights_epoch = 0;
  double seconds = 0;
};

struct Task {
  std::string model;  // architecture name, or kBaseline
  int fold = 0;
  FoldResult result;
};

double Mean(const std::vector<double>& v);
double SampleSd(const std::vector<double>& v);  // 0 for fewer than two values

// One model's RMSE by group, pooled over its folds.
struct Pooled {
  std::map<int32_t, Rmse> by_neighbours;
  std::map<int32_t, Rmse> by_lane;
};
Pooled PoolGroups(const std::vector<Task>& tasks, const std::string& model);

nlohmann::json Json(const Rmse& r);  // {"pieces", "rmse_m"}

// A Markdown table of every model's pooled RMSE per group: one row per group and model, the
// groups in ascending order, or descending with `largest_first`. The last model must be the
// baseline, which saw every piece. False when no piece has a group.
bool GroupTable(std::string& md, const std::vector<Task>& tasks,
                const std::vector<std::string>& models, const std::string& group_name,
                std::map<int32_t, Rmse> Pooled::*groups, bool largest_first);

}  // namespace trajpred

#endif  // TRAJPRED_TRAIN_CROSSVAL_TABLES_H_
