#include "model/core/model_params.h"

#include <cmath>
#include <random>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"

namespace trajpred {
namespace {

std::string ShapeString(const std::vector<int64_t>& shape) {
  return absl::StrCat("[", absl::StrJoin(shape, ", "), "]");
}

// Copies a row-major tensor into a column-major Eigen matrix of the same shape.
MatrixT<float> ToMatrix(const Tensor& t) {
  const int rows = static_cast<int>(t.shape[0]);
  const int cols = t.shape.size() > 1 ? static_cast<int>(t.data.size() / rows) : 1;
  MatrixT<float> m(rows, cols);
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) m(r, c) = t.data[static_cast<size_t>(r) * cols + c];
  }
  return m;
}

VectorT<float> ToVector(const Tensor& t) {
  return Eigen::Map<const VectorT<float>>(t.data.data(), static_cast<Eigen::Index>(t.data.size()));
}

Tensor FromMatrix(const MatrixT<float>& m) {
  Tensor t{{m.rows(), m.cols()}, std::vector<float>(static_cast<size_t>(m.size()))};
  for (int r = 0; r < m.rows(); ++r) {
    for (int c = 0; c < m.cols(); ++c) t.data[static_cast<size_t>(r) * m.cols() + c] = m(r, c);
  }
  return t;
}

Tensor FromVector(const VectorT<float>& v) {
  return Tensor{{v.size()}, std::vector<float>(v.data(), v.data() + v.size())};
}

void PutLinear(TensorMap& out, const std::string& name, const LinearParams<float>& p) {
  out[name + ".weight"] = FromMatrix(p.weight);
  out[name + ".bias"] = FromVector(p.bias);
}

void PutConv(TensorMap& out, const std::string& name, const Conv2x2Params<float>& p) {
  const int outc = p.out();
  const int inc = p.in() / 4;
  Tensor w{{outc, inc, 2, 2}, std::vector<float>(static_cast<size_t>(p.weight.size()))};
  UnpackConv2x2Kernel(p.weight, w.data.data());
  out[name + ".weight"] = std::move(w);
  out[name + ".bias"] = FromVector(p.bias);
}

void PutLstm(TensorMap& out, const std::string& name, const LstmParams<float>& p) {
  out[name + ".weight_ih_l0"] = FromMatrix(p.w_ih);
  out[name + ".weight_hh_l0"] = FromMatrix(p.w_hh);
  out[name + ".bias_ih_l0"] = FromVector(p.b_ih);
  out[name + ".bias_hh_l0"] = FromVector(p.b_hh);
}

}  // namespace

absl::StatusOr<ModelParams<float>> ParamsFromTensors(Architecture arch, const TensorMap& tensors) {
  const ArchitectureTraits traits = TraitsOf(arch);
  const std::vector<TensorSpec> specs = ExpectedTensors(arch);
  const std::string arch_name(ArchitectureName(arch));
  for (const TensorSpec& spec : specs) {
    auto it = tensors.find(spec.name);
    if (it == tensors.end()) {
      return absl::InvalidArgumentError(absl::StrCat("tensor '", spec.name, "' is missing (",
                                                     arch_name, " needs it with shape ",
                                                     ShapeString(spec.shape), ")"));
    }
    if (it->second.shape != spec.shape) {
      return absl::InvalidArgumentError(absl::StrCat("tensor '", spec.name, "' has shape ",
                                                     ShapeString(it->second.shape), ", ", arch_name,
                                                     " needs ", ShapeString(spec.shape)));
    }
    const std::vector<float>& data = it->second.data;
    for (size_t i = 0; i < data.size(); ++i) {
      if (!std::isfinite(data[i])) {
        return absl::InvalidArgumentError(
            absl::StrCat("tensor '", spec.name, "' element ", i, " is not finite (", data[i], ")"));
      }
    }
  }
  if (tensors.size() != specs.size()) {
    for (const auto& [name, tensor] : tensors) {
      bool expected = false;
      for (const TensorSpec& spec : specs) expected = expected || spec.name == name;
      if (!expected) {
        return absl::InvalidArgumentError(
            absl::StrCat("tensor '", name, "' is not part of ", arch_name));
      }
    }
  }

  ModelParams<float> p;
  p.arch = arch;
  if (!traits.has_weights) return p;
  auto linear = [&](const std::string& name) {
    return LinearParams<float>{ToMatrix(tensors.at(name + ".weight")),
                               ToVector(tensors.at(name + ".bias"))};
  };
  auto lstm = [&](const std::string& name) {
    return LstmParams<float>{
        ToMatrix(tensors.at(name + ".weight_ih_l0")), ToMatrix(tensors.at(name + ".weight_hh_l0")),
        ToVector(tensors.at(name + ".bias_ih_l0")), ToVector(tensors.at(name + ".bias_hh_l0"))};
  };
  auto conv = [&](const std::string& name) {
    const Tensor& w = tensors.at(name + ".weight");
    return Conv2x2Params<float>{
        PackConv2x2Kernel<float>(w.data.data(), static_cast<int>(w.shape[0]),
                                 static_cast<int>(w.shape[1])),
        ToVector(tensors.at(name + ".bias"))};
  };
  p.emb = linear("emb");
  p.enc = lstm("enc");
  if (traits.has_ego_channel) p.fc_e = linear("fc_e");
  if (traits.has_cnn) {
    p.conv1 = conv("conv1");
    p.conv2 = conv("conv2");
  }
  if (traits.has_fc_interaction) p.fc_i = linear("fc_i");
  if (traits.has_cnn || traits.has_fc_interaction) p.fc_n = linear("fc_n");
  p.dec = lstm("dec");
  p.out = linear("out");
  return p;
}

TensorMap TensorsFromParams(const ModelParams<float>& p) {
  const ArchitectureTraits traits = TraitsOf(p.arch);
  TensorMap out;
  if (!traits.has_weights) return out;
  PutLinear(out, "emb", p.emb);
  PutLstm(out, "enc", p.enc);
  if (traits.has_ego_channel) PutLinear(out, "fc_e", p.fc_e);
  if (traits.has_cnn) {
    PutConv(out, "conv1", p.conv1);
    PutConv(out, "conv2", p.conv2);
  }
  if (traits.has_fc_interaction) PutLinear(out, "fc_i", p.fc_i);
  if (traits.has_cnn || traits.has_fc_interaction) PutLinear(out, "fc_n", p.fc_n);
  PutLstm(out, "dec", p.dec);
  PutLinear(out, "out", p.out);
  return out;
}

ModelParams<float> InitParams(Architecture arch, uint64_t seed) {
  std::mt19937_64 rng(seed);
  // Every tensor is uniform in ±bound; the bound depends on the layer kind (PyTorch defaults).
  TensorMap tensors;
  for (const TensorSpec& spec : ExpectedTensors(arch)) {
    const bool is_lstm = spec.name.rfind("enc.", 0) == 0 || spec.name.rfind("dec.", 0) == 0;
    double fan = 1;
    if (is_lstm) {
      fan = spec.name.rfind("enc.", 0) == 0 ? kEncoderHidden : kDecoderHidden;
    } else {
      // weight (out, in[, kh, kw]) and its bias share the weight's fan_in.
      const std::string weight_name = spec.name.substr(0, spec.name.rfind('.')) + ".weight";
      for (const TensorSpec& w : ExpectedTensors(arch)) {
        if (w.name != weight_name) continue;
        fan = 1;
        for (size_t d = 1; d < w.shape.size(); ++d) fan *= static_cast<double>(w.shape[d]);
      }
    }
    const float bound = static_cast<float>(1.0 / std::sqrt(fan));
    std::uniform_real_distribution<float> dist(-bound, bound);
    int64_t count = 1;
    for (int64_t d : spec.shape) count *= d;
    Tensor t{spec.shape, std::vector<float>(static_cast<size_t>(count))};
    for (float& v : t.data) v = dist(rng);
    tensors[spec.name] = std::move(t);
  }
  return *ParamsFromTensors(arch, tensors);
}

}  // namespace trajpred
