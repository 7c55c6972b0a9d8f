// Conv2d with a 2×2 kernel, stride 1, no padding, over small grids of feature vectors.
//
// A grid of H × W cells with C channels per sample is stored as C × (n·H·W) columns in
// (sample, row, col) order. The convolution is an im2col into 4C × (n·(H−1)·(W−1)) patches,
// each patch the four cells (r,c), (r,c+1), (r+1,c), (r+1,c+1) stacked, followed by one matrix
// product with the kernel packed as out × (kh, kw, in). When the grid is 2 × 2, the patch of a
// sample is the sample's whole grid, so the input itself is the patch matrix (4C × n).
#ifndef TRAJPRED_MODEL_LAYERS_CONV2X2_H_
#define TRAJPRED_MODEL_LAYERS_CONV2X2_H_

#include <cstdint>

#include "model/layers/linear.h"
#include "model/layers/tensor_types.h"

namespace trajpred {

// The kernel in packed form: weight is out × 4·in with columns ordered (kh, kw, in).
template <typename T>
using Conv2x2Params = LinearParams<T>;

// PyTorch's (out, in, 2, 2) row-major kernel → packed form, and back.
template <typename T>
MatrixT<T> PackConv2x2Kernel(const float* torch_weight, int out, int in) {
  MatrixT<T> packed(out, 4 * in);
  for (int o = 0; o < out; ++o) {
    for (int i = 0; i < in; ++i) {
      for (int k = 0; k < 4; ++k) {  // k = kh·2 + kw
        packed(o, k * in + i) =
            static_cast<T>(torch_weight[(static_cast<int64_t>(o) * in + i) * 4 + k]);
      }
    }
  }
  return packed;
}

template <typename T>
void UnpackConv2x2Kernel(const MatrixT<T>& packed, float* torch_weight) {
  const int out = static_cast<int>(packed.rows());
  const int in = static_cast<int>(packed.cols()) / 4;
  for (int o = 0; o < out; ++o) {
    for (int i = 0; i < in; ++i) {
      for (int k = 0; k < 4; ++k) {
        torch_weight[(static_cast<int64_t>(o) * in + i) * 4 + k] =
            static_cast<float>(packed(o, k * in + i));
      }
    }
  }
}

// patches (4C × n·(H−1)(W−1)) from grid (C × n·H·W); see the file comment for the orders.
template <typename T>
void Conv2x2Im2Col(const ConstMatRef<T>& grid, int height, int width, MatRef<T> patches) {
  const int channels = static_cast<int>(grid.rows());
  const int cells = height * width;
  const int samples = static_cast<int>(grid.cols()) / cells;
  int column = 0;
  for (int s = 0; s < samples; ++s) {
    const int base = s * cells;
    for (int r = 0; r + 1 < height; ++r) {
      for (int c = 0; c + 1 < width; ++c, ++column) {
        patches.col(column).segment(0, channels) = grid.col(base + r * width + c);
        patches.col(column).segment(channels, channels) = grid.col(base + r * width + c + 1);
        patches.col(column).segment(2 * channels, channels) = grid.col(base + (r + 1) * width + c);
        patches.col(column).segment(3 * channels, channels) =
            grid.col(base + (r + 1) * width + c + 1);
      }
    }
  }
}

// The adjoint of Conv2x2Im2Col: adds each patch column's four cell gradients back onto the
// cells they were copied from. dgrid (C × n·H·W) must be zeroed (or hold gradients to add to).
// The convolution's own backward is LinearBackward on (patches, dy) with the packed kernel.
template <typename T>
void Conv2x2Col2ImAdd(const ConstMatRef<T>& dpatches, int height, int width, MatRef<T> dgrid) {
  const int channels = static_cast<int>(dgrid.rows());
  const int cells = height * width;
  const int samples = static_cast<int>(dgrid.cols()) / cells;
  int column = 0;
  for (int s = 0; s < samples; ++s) {
    const int base = s * cells;
    for (int r = 0; r + 1 < height; ++r) {
      for (int c = 0; c + 1 < width; ++c, ++column) {
        dgrid.col(base + r * width + c) += dpatches.col(column).segment(0, channels);
        dgrid.col(base + r * width + c + 1) += dpatches.col(column).segment(channels, channels);
        dgrid.col(base + (r + 1) * width + c) +=
            dpatches.col(column).segment(2 * channels, channels);
        dgrid.col(base + (r + 1) * width + c + 1) +=
            dpatches.col(column).segment(3 * channels, channels);
      }
    }
  }
}

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_LAYERS_CONV2X2_H_
