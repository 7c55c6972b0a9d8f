#include "model/core/layer_table.h"

#include <string>
#include <type_traits>

#include "gtest/gtest.h"
#include "model/core/architecture.h"
#include "model/core/model_params.h"

namespace trajpred {
namespace {

class LayerTableTest : public ::testing::TestWithParam<Architecture> {};

// Every row is bound to the member that holds it: the member's shape follows from the row.
TEST_P(LayerTableTest, EachLayerIsBoundToAMemberOfItsShape) {
  const ModelParams<float> p = InitParams(GetParam(), 3);
  ForEachLayer(
      p.arch,
      [](const LayerSpec& layer, const auto& params) {
        if constexpr (std::is_same_v<std::decay_t<decltype(params)>, LstmParams<float>>) {
          ASSERT_EQ(layer.kind, LayerKind::kLstm) << layer.name;
          EXPECT_EQ(params.in(), layer.in) << layer.name;
          EXPECT_EQ(params.hidden(), layer.out) << layer.name;
          EXPECT_EQ(params.w_ih.rows(), 4 * layer.out) << layer.name;
          EXPECT_EQ(params.b_ih.size(), 4 * layer.out) << layer.name;
          EXPECT_EQ(params.b_hh.size(), 4 * layer.out) << layer.name;
        } else {
          ASSERT_NE(layer.kind, LayerKind::kLstm) << layer.name;
          const int in = layer.kind == LayerKind::kConv2x2 ? 4 * layer.in : layer.in;
          EXPECT_EQ(params.in(), in) << layer.name;
          EXPECT_EQ(params.out(), layer.out) << layer.name;
          EXPECT_EQ(params.bias.size(), layer.out) << layer.name;
        }
      },
      p);
}

// Every member that holds values is visited exactly once (a row bound to another row's member
// would visit that member twice and leave its own empty).
TEST_P(LayerTableTest, VisitsEveryHeldTensorOnce) {
  const ModelParams<float> p = InitParams(GetParam(), 3);
  int64_t visited = 0;
  ForEachLayer(
      p.arch,
      [&](const LayerSpec& layer, const auto& params) {
        ForEachTensor(
            layer,
            [&](absl::string_view, absl::Span<const int64_t>, const auto& member) {
              visited += member.size();
            },
            params);
      },
      p);
  auto linear = [](const LinearParams<float>& l) { return l.weight.size() + l.bias.size(); };
  auto lstm = [](const LstmParams<float>& l) {
    return l.w_ih.size() + l.w_hh.size() + l.b_ih.size() + l.b_hh.size();
  };
  const int64_t held = linear(p.emb) + lstm(p.enc) + linear(p.fc_e) + linear(p.conv1) +
                       linear(p.conv2) + linear(p.fc_i) + linear(p.fc_n) + lstm(p.dec) +
                       linear(p.out);
  EXPECT_EQ(visited, held);
}

INSTANTIATE_TEST_SUITE_P(AllArchitectures, LayerTableTest, ::testing::ValuesIn(AllArchitectures()),
                         [](const ::testing::TestParamInfo<Architecture>& info) {
                           return std::string(ArchitectureName(info.param));
                         });

}  // namespace
}  // namespace trajpred
