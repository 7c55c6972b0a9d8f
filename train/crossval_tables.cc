#include "train/crossval_tables.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace trajpred {

double Mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

double SampleSd(const std::vector<double>& v) {
  if (v.size() < 2) return 0;
  const double m = Mean(v);
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / static_cast<double>(v.size() - 1));
}

Pooled PoolGroups(const std::vector<Task>& tasks, const std::string& model) {
  std::map<int32_t, std::vector<Rmse>> neighbours, lanes;
  for (const Task& t : tasks) {
    if (t.model != model) continue;
    for (int k = 0; k < kSlots; ++k) {
      if (t.result.eval.by_neighbours[k].pieces > 0) {
        neighbours[k].push_back(t.result.eval.by_neighbours[k]);
      }
    }
    for (const auto& [lane, rmse] : t.result.eval.by_lane) lanes[lane].push_back(rmse);
  }
  Pooled out;
  for (const auto& [k, parts] : neighbours) out.by_neighbours[k] = PoolRmse(parts);
  for (const auto& [lane, parts] : lanes) out.by_lane[lane] = PoolRmse(parts);
  return out;
}

nlohmann::json Json(const Rmse& r) { return {{"pieces", r.pieces}, {"rmse_m", r.metres}}; }

// A Markdown table of every model's pooled RMSE per group: one row per group and model, the
// groups in ascending order, or descending with `largest_first` (present neighbours: the
// complete scenes first, as `trajpred evaluate` prints them). False when no piece has a group.
bool GroupTable(std::string& md, const std::vector<Task>& tasks,
                const std::vector<std::string>& models, const std::string& group_name,
                std::map<int32_t, Rmse> Pooled::*groups, bool largest_first) {
  std::vector<Pooled> pooled;
  for (const std::string& m : models) pooled.push_back(PoolGroups(tasks, m));
  const std::map<int32_t, Rmse>& keys = pooled.back().*groups;  // the baseline saw every piece
  if (keys.empty()) return false;
  absl::StrAppend(&md, "\nPooled over the folds, by ", group_name, ":\n\n| ", group_name,
                  " | pieces | model | 1 s | 2 s | 3 s | 4 s | 5 s |\n",
                  "|---|---|---|---|---|---|---|---|\n");
  std::vector<int32_t> order;
  for (const auto& [key, rmse] : keys) order.push_back(key);
  if (largest_first) std::reverse(order.begin(), order.end());
  for (int32_t key : order) {
    for (size_t i = 0; i < models.size(); ++i) {
      const auto it = (pooled[i].*groups).find(key);
      if (it == (pooled[i].*groups).end()) continue;
      absl::StrAppend(&md, "| ", key, " | ", it->second.pieces, " | ", models[i]);
      for (double v : it->second.metres) absl::StrAppendFormat(&md, " | %.2f", v);
      absl::StrAppend(&md, " |\n");
    }
  }
  return true;
}

}  // namespace trajpred
