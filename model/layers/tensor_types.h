// Eigen types shared by the layers. Activations are stored one column per sample (or per
// sample and time step), column-major, so that a layer over a batch is one matrix product.
// Everything is templated on the scalar so that training can check gradients in double.
#ifndef TRAJPRED_MODEL_LAYERS_TENSOR_TYPES_H_
#define TRAJPRED_MODEL_LAYERS_TENSOR_TYPES_H_

#include <Eigen/Core>

namespace trajpred {

template <typename T>
using MatrixT = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
template <typename T>
using VectorT = Eigen::Matrix<T, Eigen::Dynamic, 1>;

// Writable and read-only views: accept matrices, blocks and Maps with any outer stride,
// without copying.
template <typename T>
using MatRef = Eigen::Ref<MatrixT<T>>;
template <typename T>
using ConstMatRef = Eigen::Ref<const MatrixT<T>>;

// A view of `cols` columns of `rows` values, `stride` values apart, over raw memory.
template <typename T>
using StridedMap = Eigen::Map<MatrixT<T>, Eigen::Unaligned, Eigen::OuterStride<>>;
template <typename T>
using ConstStridedMap = Eigen::Map<const MatrixT<T>, Eigen::Unaligned, Eigen::OuterStride<>>;

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_LAYERS_TENSOR_TYPES_H_
