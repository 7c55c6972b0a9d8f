#include "model/training/layer_groups.h"

#include <algorithm>
#include <cmath>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "model/core/layer_table.h"

namespace trajpred {

std::vector<std::string> AllLayerGroups() { return {"encoder", "ego", "interaction", "decoder"}; }

std::string LayerGroupOfLayer(absl::string_view layer) {
  if (layer == "emb" || layer == "enc") return "encoder";
  if (layer == "fc_e") return "ego";
  if (layer == "conv1" || layer == "conv2" || layer == "fc_i" || layer == "fc_n") {
    return "interaction";
  }
  if (layer == "dec" || layer == "out") return "decoder";
  return "";
}

std::vector<std::string> LayerGroupsOf(Architecture arch) {
  std::vector<std::string> has;
  ForEachLayer(arch, [&](const LayerSpec& layer) {
    const std::string group = LayerGroupOfLayer(layer.name);
    if (std::find(has.begin(), has.end(), group) == has.end()) has.push_back(group);
  });
  std::vector<std::string> out;
  for (const std::string& g : AllLayerGroups()) {
    if (std::find(has.begin(), has.end(), g) != has.end()) out.push_back(g);
  }
  return out;
}

absl::StatusOr<std::vector<double>> TensorLrScales(Architecture arch,
                                                   const std::map<std::string, double>& scales) {
  const std::vector<std::string> groups = LayerGroupsOf(arch);
  for (const auto& [group, factor] : scales) {
    if (std::find(groups.begin(), groups.end(), group) == groups.end()) {
      return absl::InvalidArgumentError(
          absl::StrCat("layer group '", group, "': ", ArchitectureName(arch), " has the groups ",
                       absl::StrJoin(groups, ", ")));
    }
    if (!std::isfinite(factor) || factor < 0 || factor > 1e6) {
      return absl::InvalidArgumentError(absl::StrCat("layer group '", group,
                                                     "': learning-rate factor must be in [0, "
                                                     "1e6], got ",
                                                     factor));
    }
  }
  std::vector<double> out;
  ForEachLayer(arch, [&](const LayerSpec& layer) {
    auto it = scales.find(LayerGroupOfLayer(layer.name));
    const double factor = it == scales.end() ? 1.0 : it->second;
    ForEachTensor(layer,
                  [&](absl::string_view, absl::Span<const int64_t>) { out.push_back(factor); });
  });
  return out;
}

}  // namespace trajpred
