#include "model/core/model_params.h"

#include <cmath>
#include <random>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/types/span.h"
#include "model/core/layer_table.h"

namespace trajpred {

absl::string_view OutputBaseName(OutputBase base) {
  return base == OutputBase::kConstantVelocity ? "constant_velocity" : "origin";
}

absl::StatusOr<OutputBase> ParseOutputBase(absl::string_view name) {
  if (name == "origin") return OutputBase::kOrigin;
  if (name == "constant_velocity") return OutputBase::kConstantVelocity;
  return absl::InvalidArgumentError(
      absl::StrCat("output base '", name, "' is neither origin nor constant_velocity"));
}
namespace {

std::string ShapeString(const std::vector<int64_t>& shape) {
  return absl::StrCat("[", absl::StrJoin(shape, ", "), "]");
}

// A rank-4 tensor is a Conv2d kernel (layer_table.h), held packed (conv2x2.h); any other
// weight is a row-major matrix held column-major.
void FromTorch(const Tensor& t, MatrixT<float>& m) {
  const int rows = static_cast<int>(t.shape[0]);
  if (t.shape.size() == 4) {
    m = PackConv2x2Kernel<float>(t.data.data(), rows, static_cast<int>(t.shape[1]));
    return;
  }
  const int cols = static_cast<int>(t.data.size() / rows);
  m = Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
      t.data.data(), rows, cols);
}

void FromTorch(const Tensor& t, VectorT<float>& v) {
  v = Eigen::Map<const VectorT<float>>(t.data.data(), static_cast<Eigen::Index>(t.data.size()));
}

// The member's own shape rather than the table's, so that what is written is what is held.
Tensor ToTorch(absl::Span<const int64_t> torch_shape, const MatrixT<float>& m) {
  Tensor t{{m.rows(), m.cols()}, std::vector<float>(static_cast<size_t>(m.size()))};
  if (torch_shape.size() == 4) {
    t.shape = {m.rows(), m.cols() / 4, 2, 2};
    UnpackConv2x2Kernel(m, t.data.data());
    return t;
  }
  Eigen::Map<Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
      t.data.data(), m.rows(), m.cols()) = m;
  return t;
}

Tensor ToTorch(absl::Span<const int64_t>, const VectorT<float>& v) {
  return Tensor{{v.size()}, std::vector<float>(v.data(), v.data() + v.size())};
}

// PyTorch's default initialisation draws every tensor of a layer uniformly in ±1/√k: k is the
// weight's fan-in for Linear and Conv2d (their bias included), the hidden size for LSTM.
double InitFanIn(const LayerSpec& layer) {
  switch (layer.kind) {
    case LayerKind::kLinear:
      return layer.in;
    case LayerKind::kConv2x2:
      return 4.0 * layer.in;
    case LayerKind::kLstm:
      return layer.out;
  }
  return 1;
}

}  // namespace

absl::StatusOr<ModelParams<float>> ParamsFromTensors(Architecture arch, const TensorMap& tensors) {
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
  ForEachLayer(
      arch,
      [&](const LayerSpec& layer, auto& params) {
        ForEachTensor(
            layer,
            [&](absl::string_view suffix, absl::Span<const int64_t>, auto& member) {
              FromTorch(tensors.at(TensorName(layer, suffix)), member);
            },
            params);
      },
      p);
  return p;
}

TensorMap TensorsFromParams(const ModelParams<float>& p) {
  TensorMap out;
  ForEachLayer(
      p.arch,
      [&](const LayerSpec& layer, const auto& params) {
        ForEachTensor(
            layer,
            [&](absl::string_view suffix, absl::Span<const int64_t> shape, const auto& member) {
              out[TensorName(layer, suffix)] = ToTorch(shape, member);
            },
            params);
      },
      p);
  return out;
}

ModelParams<float> InitParams(Architecture arch, uint64_t seed) {
  std::mt19937_64 rng(seed);
  TensorMap tensors;
  ForEachLayer(arch, [&](const LayerSpec& layer) {
    const float bound = static_cast<float>(1.0 / std::sqrt(InitFanIn(layer)));
    ForEachTensor(layer, [&](absl::string_view suffix, absl::Span<const int64_t> shape) {
      std::uniform_real_distribution<float> dist(-bound, bound);
      int64_t count = 1;
      for (int64_t d : shape) count *= d;
      Tensor t{{shape.begin(), shape.end()}, std::vector<float>(static_cast<size_t>(count))};
      for (float& v : t.data) v = dist(rng);
      tensors[TensorName(layer, suffix)] = std::move(t);
    });
  });
  return *ParamsFromTensors(arch, tensors);
}

}  // namespace trajpred
