#include "model/dataset/merge.h"

#include <map>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "model/core/scene_layout.h"
#include "model/dataset/provenance.h"

namespace trajpred {

Dataset MergeDatasets(absl::Span<const MergeInput> inputs, const MergeOptions& options) {
  Dataset merged;
  merged.options["builder"] = "trajpred merge";
  if (options.speed) merged.options["speed_m_s"] = SpeedBandName(*options.speed);
  std::map<std::string, uint32_t> source_index;  // by SHA-256, or path when it has none
  std::vector<std::string> paths, identities;
  for (size_t k = 0; k < inputs.size(); ++k) {
    const Dataset& input = *inputs[k].dataset;
    paths.push_back(inputs[k].path);
    identities.push_back(DatasetSha256(input));
    for (const auto& [key, value] : input.options) {
      merged.options[absl::StrCat("input", k + 1, ".", key)] = value;
    }
    std::vector<uint32_t> renumbered;
    for (const DatasetSource& source : input.sources) {
      const std::string key =
          source.sha256.empty() ? absl::StrCat("path:", source.path) : source.sha256;
      auto [it, added] =
          source_index.try_emplace(key, static_cast<uint32_t>(merged.sources.size()));
      if (added) merged.sources.push_back(source);
      renumbered.push_back(it->second);
    }
    for (size_t i = 0; i < input.size(); ++i) {
      if (options.speed && !options.speed->Contains(EgoSpeedMs(input.scene(i)))) continue;
      PieceInfo piece = input.pieces[i];
      piece.source = renumbered[piece.source];
      merged.pieces.push_back(piece);
      merged.scenes.insert(merged.scenes.end(), input.scene(i), input.scene(i) + kSceneFloats);
      merged.futures.insert(merged.futures.end(), input.future(i), input.future(i) + kFutureFloats);
    }
  }
  merged.options["inputs"] = absl::StrJoin(paths, ",");
  merged.options["inputs_pieces_sha256"] = absl::StrJoin(identities, ",");
  return merged;
}

}  // namespace trajpred
