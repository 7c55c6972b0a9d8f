// The layers against straightforward scalar loops written from the PyTorch definitions.
#include <cmath>
#include <random>

#include "gtest/gtest.h"
#include "model/layers/conv2x2.h"
#include "model/layers/leaky_relu.h"
#include "model/layers/linear.h"
#include "model/layers/lstm.h"

namespace trajpred {
namespace {

MatrixT<double> Random(int rows, int cols, std::mt19937& rng) {
  std::uniform_real_distribution<double> dist(-1.0, 1.0);
  MatrixT<double> m(rows, cols);
  for (int i = 0; i < m.size(); ++i) m.data()[i] = dist(rng);
  return m;
}

double Sigmoid(double x) { return 1.0 / (1.0 + std::exp(-x)); }

TEST(LinearTest, MatchesLoops) {
  std::mt19937 rng(1);
  LinearParams<double> p{Random(5, 3, rng), Random(5, 1, rng)};
  MatrixT<double> x = Random(3, 4, rng), y(5, 4);
  LinearForward<double>(p, x, y);
  for (int n = 0; n < 4; ++n) {
    for (int o = 0; o < 5; ++o) {
      double expected = p.bias(o);
      for (int i = 0; i < 3; ++i) expected += p.weight(o, i) * x(i, n);
      EXPECT_NEAR(y(o, n), expected, 1e-12);
    }
  }
}

TEST(LinearTest, WritesIntoStridedViews) {
  std::mt19937 rng(2);
  LinearParams<double> p{Random(2, 3, rng), Random(2, 1, rng)};
  MatrixT<double> x = Random(3, 2, rng);
  std::vector<double> buffer(10, -7.0);  // columns 5 apart, rows 2..3 of each
  StridedMap<double> view(buffer.data() + 2, 2, 2, Eigen::OuterStride<>(5));
  LinearForward<double>(p, x, view);
  MatrixT<double> dense(2, 2);
  LinearForward<double>(p, x, dense);
  EXPECT_EQ(buffer[0], -7.0);
  EXPECT_EQ(buffer[1], -7.0);
  EXPECT_EQ(buffer[4], -7.0);
  EXPECT_DOUBLE_EQ(buffer[2], dense(0, 0));
  EXPECT_DOUBLE_EQ(buffer[3], dense(1, 0));
  EXPECT_DOUBLE_EQ(buffer[7], dense(0, 1));
  EXPECT_DOUBLE_EQ(buffer[8], dense(1, 1));
}

TEST(LeakyReluTest, SlopeOnNegativesOnly) {
  MatrixT<float> x(1, 5);
  x << -2.0f, -0.5f, 0.0f, 0.5f, 3.0f;
  LeakyReluInPlace<float>(x, 0.1f);
  EXPECT_FLOAT_EQ(x(0, 0), -0.2f);
  EXPECT_FLOAT_EQ(x(0, 1), -0.05f);
  EXPECT_FLOAT_EQ(x(0, 2), 0.0f);
  EXPECT_FLOAT_EQ(x(0, 3), 0.5f);
  EXPECT_FLOAT_EQ(x(0, 4), 3.0f);
}

// Runs an LSTM over a sequence one sample at a time with scalar loops (PyTorch's equations).
MatrixT<double> NaiveLstm(const LstmParams<double>& p, const std::vector<MatrixT<double>>& xs) {
  const int hid = p.hidden();
  const int n = static_cast<int>(xs[0].cols());
  MatrixT<double> h = MatrixT<double>::Zero(hid, n), c = MatrixT<double>::Zero(hid, n);
  for (const MatrixT<double>& x : xs) {
    MatrixT<double> h_next(hid, n), c_next(hid, n);
    for (int s = 0; s < n; ++s) {
      for (int j = 0; j < hid; ++j) {
        double g[4];
        for (int k = 0; k < 4; ++k) {
          const int row = k * hid + j;
          g[k] = p.b_ih(row) + p.b_hh(row);
          for (int i = 0; i < p.in(); ++i) g[k] += p.w_ih(row, i) * x(i, s);
          for (int i = 0; i < hid; ++i) g[k] += p.w_hh(row, i) * h(i, s);
        }
        c_next(j, s) = Sigmoid(g[1]) * c(j, s) + Sigmoid(g[0]) * std::tanh(g[2]);
        h_next(j, s) = Sigmoid(g[3]) * std::tanh(c_next(j, s));
      }
    }
    h = h_next;
    c = c_next;
  }
  return h;
}

TEST(LstmTest, ProjectionAndStepsMatchLoops) {
  std::mt19937 rng(3);
  const int in = 3, hid = 4, n = 5, steps = 6;
  LstmParams<double> p{Random(4 * hid, in, rng), Random(4 * hid, hid, rng), Random(4 * hid, 1, rng),
                       Random(4 * hid, 1, rng)};
  std::vector<MatrixT<double>> xs;
  for (int t = 0; t < steps; ++t) xs.push_back(Random(in, n, rng));

  MatrixT<double> gates(4 * hid, n), h(hid, n), c(hid, n), gin(4 * hid, n);
  for (int t = 0; t < steps; ++t) {
    LstmInputProjection<double>(p, xs[t], gin);
    LstmStep<double>(p, gin, h, c, t == 0, gates, c, h);  // state updated in place
  }
  const MatrixT<double> expected = NaiveLstm(p, xs);
  EXPECT_LT((h - expected).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(LstmTest, FloatGatesMatchDoubleWithinFloatPrecision) {
  std::mt19937 rng(4);
  const int in = 16, hid = 32, n = 9;
  LstmParams<double> pd{Random(4 * hid, in, rng), Random(4 * hid, hid, rng),
                        Random(4 * hid, 1, rng), Random(4 * hid, 1, rng)};
  LstmParams<float> pf{pd.w_ih.cast<float>(), pd.w_hh.cast<float>(), pd.b_ih.cast<float>(),
                       pd.b_hh.cast<float>()};
  MatrixT<double> x = 4.0 * Random(in, n, rng);  // gates well into saturation
  MatrixT<double> gd(4 * hid, n), hd(hid, n), cd(hid, n), ind(4 * hid, n);
  MatrixT<float> gf(4 * hid, n), hf(hid, n), cf(hid, n), inf(4 * hid, n);
  for (int t = 0; t < 3; ++t) {
    LstmInputProjection<double>(pd, x, ind);
    LstmStep<double>(pd, ind, hd, cd, t == 0, gd, cd, hd);
    LstmInputProjection<float>(pf, x.cast<float>(), inf);
    LstmStep<float>(pf, inf, hf, cf, t == 0, gf, cf, hf);
  }
  EXPECT_LT((hf.cast<double>() - hd).cwiseAbs().maxCoeff(), 1e-5);
}

TEST(Conv2x2Test, PackedKernelMatchesDirectConvolution) {
  std::mt19937 rng(5);
  const int in = 3, out = 4, height = 3, width = 3, n = 2;
  // PyTorch layout (out, in, kh, kw).
  std::vector<float> torch_weight(out * in * 4);
  std::uniform_real_distribution<float> dist(-1.0f, 1.0f);
  for (float& w : torch_weight) w = dist(rng);
  Conv2x2Params<float> p{PackConv2x2Kernel<float>(torch_weight.data(), out, in),
                         Random(out, 1, rng).cast<float>()};
  MatrixT<float> grid = Random(in, n * height * width, rng).cast<float>();
  MatrixT<float> patches(4 * in, n * 4), result(out, n * 4);
  Conv2x2Im2Col<float>(grid, height, width, patches);
  LinearForward<float>(p, patches, result);
  for (int s = 0; s < n; ++s) {
    for (int r = 0; r < 2; ++r) {
      for (int c = 0; c < 2; ++c) {
        for (int o = 0; o < out; ++o) {
          double expected = p.bias(o);
          for (int i = 0; i < in; ++i) {
            for (int kh = 0; kh < 2; ++kh) {
              for (int kw = 0; kw < 2; ++kw) {
                expected += torch_weight[((o * in + i) * 2 + kh) * 2 + kw] *
                            grid(i, s * 9 + (r + kh) * width + (c + kw));
              }
            }
          }
          EXPECT_NEAR(result(o, s * 4 + r * 2 + c), expected, 1e-5);
        }
      }
    }
  }
}

TEST(Conv2x2Test, UnpackInvertsPack) {
  std::vector<float> torch_weight(2 * 3 * 4);
  for (size_t i = 0; i < torch_weight.size(); ++i) torch_weight[i] = static_cast<float>(i);
  MatrixT<float> packed = PackConv2x2Kernel<float>(torch_weight.data(), 2, 3);
  std::vector<float> back(torch_weight.size());
  UnpackConv2x2Kernel<float>(packed, back.data());
  EXPECT_EQ(back, torch_weight);
}

}  // namespace
}  // namespace trajpred
