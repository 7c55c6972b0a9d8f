// The layer groups a training run can freeze or give a lower learning rate, for fine-tuning a
// pre-trained model (docs/MODEL.md, "Pre-training and fine-tuning"). Groups are named by what
// the layers do, over the layer table's rows (layer_table.h):
//   encoder      emb, enc   the embedding and LSTM encoder, shared by the ego and neighbours
//   ego          fc_e       the ego channel
//   interaction  conv1, conv2, fc_i, fc_n   the social pooling (CNN or fully connected)
//   decoder      dec, out   the LSTM decoder and the output layer
// An architecture has the groups whose layers it has (vanilla_lstm: encoder, ego, decoder).
#ifndef TRAJPRED_MODEL_TRAINING_LAYER_GROUPS_H_
#define TRAJPRED_MODEL_TRAINING_LAYER_GROUPS_H_

#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "model/core/architecture.h"

namespace trajpred {

// Every group, in the order above.
std::vector<std::string> AllLayerGroups();

// The groups `arch` has, in the order above; none for constant_velocity.
std::vector<std::string> LayerGroupsOf(Architecture arch);

// The group of a layer-table row ("enc" → "encoder"); empty for a name that is no row.
std::string LayerGroupOfLayer(absl::string_view layer);

// One learning-rate factor per tensor of `arch`, in ParamTensorsOf's order: the factor of its
// layer's group in `scales`, 1 for a group not listed; 0 freezes. InvalidArgument naming the
// architecture's groups when `scales` lists a group it does not have, or a factor is not finite
// or not in [0, 1e6].
absl::StatusOr<std::vector<double>> TensorLrScales(Architecture arch,
                                                   const std::map<std::string, double>& scales);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_TRAINING_LAYER_GROUPS_H_
