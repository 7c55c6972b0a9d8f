// The one table of the network's layers (docs/MODEL.md): which architectures have each layer,
// its kind and sizes, and its PyTorch module name. Everything that lists layers or tensors is
// derived from it: the tensor set of a weights file, the conversion from and to named tensors,
// the initialisation, and the training code's views of the parameters.
#ifndef TRAJPRED_MODEL_CORE_LAYER_TABLE_H_
#define TRAJPRED_MODEL_CORE_LAYER_TABLE_H_

#include <cstdint>
#include <string>
#include <type_traits>

#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"
#include "absl/types/span.h"
#include "model/core/architecture.h"
#include "model/core/scene_layout.h"
#include "model/layers/lstm.h"

namespace trajpred {

enum class LayerKind {
  kLinear,   // nn.Linear(in, out): weight (out, in), bias (out).
  kConv2x2,  // nn.Conv2d(in, out, 2): weight (out, in, 2, 2), bias (out); held packed.
  kLstm,     // nn.LSTM(in, out), one layer: weight_ih_l0 (4·out, in), weight_hh_l0
             // (4·out, out), bias_ih_l0 and bias_hh_l0 (4·out), gates in the order i, f, g, o.
};

struct LayerSpec {
  const char* name;  // the PyTorch module name, the prefix of its tensors' names
  LayerKind kind;
  int in;   // input features, or input channels of a Conv2x2
  int out;  // output features, output channels of a Conv2x2, or hidden size of an LSTM
};

// Calls visit(layer, params.<member>...) for every layer `arch` has, in state_dict() order
// (which is also the order in which InitParams draws them). Each of `params` is a ModelParams
// of any scalar type, const or not; with none, visit(layer) sees the table alone.
template <typename Visitor, typename... Params>
void ForEachLayer(Architecture arch, Visitor&& visit, Params&... params) {
  const ArchitectureTraits a = TraitsOf(arch);
  if (!a.has_weights) return;
  using K = LayerKind;
  visit(LayerSpec{"emb", K::kLinear, kCoords, kEmbedding}, params.emb...);
  visit(LayerSpec{"enc", K::kLstm, kEmbedding, kEncoderHidden}, params.enc...);
  if (a.has_ego_channel) {
    visit(LayerSpec{"fc_e", K::kLinear, kEncoderHidden, kEgoFeatures}, params.fc_e...);
  }
  if (a.has_cnn) {
    visit(LayerSpec{"conv1", K::kConv2x2, kEncoderHidden, kConv1Channels}, params.conv1...);
    visit(LayerSpec{"conv2", K::kConv2x2, kConv1Channels, kConv2Channels}, params.conv2...);
  }
  if (a.has_fc_interaction) {
    visit(LayerSpec{"fc_i", K::kLinear, kSlots * kEncoderHidden, kFcInteractionFeatures},
          params.fc_i...);
  }
  if (a.has_cnn || a.has_fc_interaction) {
    visit(LayerSpec{"fc_n", K::kLinear, kConv2Channels, kInteractionFeatures}, params.fc_n...);
  }
  visit(LayerSpec{"dec", K::kLstm, a.decoder_input, kDecoderHidden}, params.dec...);
  visit(LayerSpec{"out", K::kLinear, kDecoderHidden, kCoords}, params.out...);
}

namespace internal {
template <typename L>
struct IsLstmParams : std::false_type {};
template <typename T>
struct IsLstmParams<LstmParams<T>> : std::true_type {};
template <typename L>
inline constexpr bool kIsLstm = IsLstmParams<std::remove_const_t<L>>::value;
}  // namespace internal

// Calls visit(suffix, shape, layers.<member>...) for every tensor of `layer`, in state_dict()
// order: suffix as in "weight" or "bias_hh_l0", shape the PyTorch one. Each of `layers` is the
// layer's parameters (LinearParams or LstmParams, as ForEachLayer hands them out); with none,
// visit(suffix, shape) sees the table alone.
template <typename Visitor, typename... Layers>
void ForEachTensor(const LayerSpec& layer, Visitor&& visit, Layers&... layers) {
  using Shape = absl::Span<const int64_t>;
  const int64_t in = layer.in;
  const int64_t out = layer.out;
  if constexpr ((internal::kIsLstm<Layers> && ...)) {
    if (layer.kind == LayerKind::kLstm) {
      const int64_t ih[] = {4 * out, in};
      const int64_t hh[] = {4 * out, out};
      const int64_t bias[] = {4 * out};
      visit(absl::string_view("weight_ih_l0"), Shape(ih), layers.w_ih...);
      visit(absl::string_view("weight_hh_l0"), Shape(hh), layers.w_hh...);
      visit(absl::string_view("bias_ih_l0"), Shape(bias), layers.b_ih...);
      visit(absl::string_view("bias_hh_l0"), Shape(bias), layers.b_hh...);
    }
  }
  if constexpr ((!internal::kIsLstm<Layers> && ...)) {
    if (layer.kind != LayerKind::kLstm) {
      const int64_t linear[] = {out, in};
      const int64_t conv[] = {out, in, 2, 2};
      const int64_t bias[] = {out};
      visit(absl::string_view("weight"),
            layer.kind == LayerKind::kConv2x2 ? Shape(conv) : Shape(linear), layers.weight...);
      visit(absl::string_view("bias"), Shape(bias), layers.bias...);
    }
  }
}

// "enc" and "weight_ih_l0" → "enc.weight_ih_l0".
inline std::string TensorName(const LayerSpec& layer, absl::string_view suffix) {
  return absl::StrCat(layer.name, ".", suffix);
}

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_CORE_LAYER_TABLE_H_
