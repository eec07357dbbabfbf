#include "transform/klt.h"

#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>

#include "util/random.h"

namespace surfelwave {
namespace {

// V rows of C correlated channels: independent normals of decreasing spread, mixed by a fixed
// matrix, plus an offset.
Eigen::MatrixXd correlated(Eigen::Index rows, Eigen::Index channels, uint64_t stream) {
  Eigen::MatrixXd z(rows, channels);
  for (Eigen::Index r = 0; r < rows; ++r)
    for (Eigen::Index c = 0; c < channels; ++c) {
      const auto k = static_cast<uint64_t>(r * channels + c);
      const double u1 = 1.0 - uniformAt(stream, 2 * k), u2 = uniformAt(stream, 2 * k + 1);
      z(r, c) = std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2) * std::pow(0.6, static_cast<double>(c));
    }
  Eigen::MatrixXd mix(channels, channels);
  for (Eigen::Index a = 0; a < channels; ++a)
    for (Eigen::Index b = 0; b < channels; ++b)
      mix(a, b) = (a == b ? 1.0 : 0.0) + uniformAt(stream + 100, static_cast<uint64_t>(a * channels + b)) - 0.5;
  Eigen::MatrixXd x = z * mix;
  for (Eigen::Index c = 0; c < channels; ++c) x.col(c).array() += 10.0 * (c + 1);
  return x;
}

Eigen::MatrixXd covarianceOf(const Eigen::MatrixXd& x) {
  const Eigen::MatrixXd centred = x.rowwise() - x.colwise().mean();
  return centred.transpose() * centred / static_cast<double>(x.rows());
}

void expectOrthonormalWithSigns(const Klt& klt) {
  const Eigen::Index c = klt.basis.cols();
  EXPECT_LT((klt.basis.transpose() * klt.basis - Eigen::MatrixXd::Identity(c, c)).cwiseAbs().maxCoeff(), 1e-13);
  for (Eigen::Index t = 0; t < c; ++t) {
    Eigen::Index largest;
    klt.basis.col(t).cwiseAbs().maxCoeff(&largest);
    EXPECT_GT(klt.basis(largest, t), 0.0) << "column " << t;
  }
  for (Eigen::Index t = 0; t + 1 < c; ++t) EXPECT_GE(klt.variance[t], klt.variance[t + 1]);
}

TEST(KltTransform, ForwardThenInverseIsTheIdentity) {
  const Eigen::MatrixXd x = correlated(5000, 6, 1);
  const Klt klt = fitKlt(x);
  Eigen::MatrixXd y = x;
  kltForward(klt, y);
  EXPECT_GT((y - x).cwiseAbs().maxCoeff(), 1.0);  // it did something
  kltInverse(klt, y);
  EXPECT_LT((y - x).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(KltFit, BasisIsOrthonormalAndDecorrelatesWithDescendingVariances) {
  const Eigen::MatrixXd x = correlated(20000, 6, 2);
  const Klt klt = fitKlt(x);
  expectOrthonormalWithSigns(klt);
  EXPECT_LT((klt.mean - x.colwise().mean().transpose()).cwiseAbs().maxCoeff(), 1e-12);
  Eigen::MatrixXd y = x;
  kltForward(klt, y);
  const Eigen::MatrixXd cov = covarianceOf(y);
  const double top = cov(0, 0);
  for (Eigen::Index a = 0; a < 6; ++a) {
    EXPECT_NEAR(cov(a, a), klt.variance[a], 1e-11 * top);
    for (Eigen::Index b = 0; b < 6; ++b)
      if (a != b) {
        EXPECT_LT(std::abs(cov(a, b)), 1e-12 * top) << a << ", " << b;
      }
  }
  EXPECT_LT(y.colwise().mean().cwiseAbs().maxCoeff(), 1e-12);
  // Total variance is preserved (orthonormal basis).
  EXPECT_NEAR(klt.variance.sum(), covarianceOf(x).trace(), 1e-11 * top);
}

TEST(KltFit, DataOnALinePutsAllVarianceInChannelZero) {
  const Eigen::Vector3d direction = Eigen::Vector3d(1.0, -2.0, 3.0).normalized(), offset(0.3, 5.0, -2.0);
  Eigen::MatrixXd x(1000, 3);
  for (Eigen::Index r = 0; r < 1000; ++r)
    x.row(r) = (offset + (4.0 * uniformAt(3, static_cast<uint64_t>(r)) - 2.0) * direction).transpose();
  const Klt klt = fitKlt(x);
  expectOrthonormalWithSigns(klt);
  EXPECT_LT((klt.basis.col(0) - direction).cwiseAbs().maxCoeff(), 1e-12);  // its largest component (3) is positive
  EXPECT_GT(klt.variance[0], 1.0);
  EXPECT_LT(klt.variance.tail(2).cwiseAbs().maxCoeff(), 1e-14);
  Eigen::MatrixXd y = x;
  kltForward(klt, y);
  EXPECT_LT(y.rightCols(2).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_GT(y.col(0).cwiseAbs().maxCoeff(), 1.0);
}

TEST(KltFit, IntegerWeightsEqualRepeatedRows) {
  const Eigen::MatrixXd x = correlated(3000, 6, 4);
  std::vector<double> weights(3000);
  Eigen::Index repeated_rows = 0;
  for (std::size_t r = 0; r < weights.size(); ++r) {
    weights[r] = static_cast<double>(r % 4);  // 0, 1, 2 or 3 copies
    repeated_rows += static_cast<Eigen::Index>(weights[r]);
  }
  Eigen::MatrixXd repeated(repeated_rows, 6);
  Eigen::Index row = 0;
  for (Eigen::Index r = 0; r < x.rows(); ++r)
    for (int copy = 0; copy < static_cast<int>(weights[static_cast<std::size_t>(r)]); ++copy) repeated.row(row++) = x.row(r);
  const Klt weighted = fitKlt(x, weights), plain = fitKlt(repeated);
  EXPECT_LT((weighted.mean - plain.mean).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((weighted.variance - plain.variance).cwiseAbs().maxCoeff(), 1e-12 * plain.variance[0]);
  EXPECT_LT((weighted.basis - plain.basis).cwiseAbs().maxCoeff(), 1e-9);
  // And weights do matter.
  EXPECT_GT((fitKlt(x).mean - weighted.mean).cwiseAbs().maxCoeff(), 1e-3);
}

TEST(KltFit, SignsAreDeterministic) {
  const Eigen::MatrixXd x = correlated(4000, 6, 5);
  const Klt a = fitKlt(x), b = fitKlt(x);
  EXPECT_EQ(a.basis, b.basis);
  EXPECT_EQ(a.mean, b.mean);
  // −x has the same covariance: the same basis, whatever sign the eigensolver returns.
  const Klt negated = fitKlt(-x);
  EXPECT_LT((negated.basis - a.basis).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((negated.mean + a.mean).cwiseAbs().maxCoeff(), 1e-12);
  // The rows in reverse order: the same statistics up to rounding, so the same basis.
  const Klt reversed = fitKlt(x.colwise().reverse());
  EXPECT_LT((reversed.basis - a.basis).cwiseAbs().maxCoeff(), 1e-9);
  expectOrthonormalWithSigns(a);
  // The transform is the same for one and two threads.
  const int threads = omp_get_max_threads();
  Eigen::MatrixXd y1 = x, y2 = x;
  omp_set_num_threads(1);
  kltForward(a, y1);
  omp_set_num_threads(2);
  kltForward(a, y2);
  omp_set_num_threads(threads);
  EXPECT_EQ(y1, y2);
}

TEST(KltFit, DegenerateCovariancesStillGiveAnOrthonormalBasis) {
  // Channel 2 constant, channels 0 and 1 uncorrelated with equal variance (a repeated eigenvalue),
  // channel 3 equal to channel 0.
  Eigen::MatrixXd x(4, 4);
  x << 1, 0, 7, 1,  //
      -1, 0, 7, -1,  //
      0, 1, 7, 0,    //
      0, -1, 7, 0;
  const Klt klt = fitKlt(x);
  expectOrthonormalWithSigns(klt);
  EXPECT_NEAR(klt.variance[0], 1.0, 1e-15);  // channels 0 and 3 together: 2 · 0.5
  EXPECT_NEAR(klt.variance[1], 0.5, 1e-15);
  EXPECT_LT(klt.variance.tail(2).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_DOUBLE_EQ(klt.mean[2], 7.0);
  Eigen::MatrixXd y = x;
  kltForward(klt, y);
  kltInverse(klt, y);
  EXPECT_LT((y - x).cwiseAbs().maxCoeff(), 1e-14);

  // Two channels of equal variance, uncorrelated: covariance 0.5 I, any rotation is a KLT.
  Eigen::MatrixXd round(4, 2);
  round << 1, 0, -1, 0, 0, 1, 0, -1;
  const Klt isotropic = fitKlt(round);
  expectOrthonormalWithSigns(isotropic);
  EXPECT_NEAR(isotropic.variance[0], 0.5, 1e-15);
  EXPECT_NEAR(isotropic.variance[1], 0.5, 1e-15);

  // All channels constant: zero variances, still orthonormal, still invertible.
  const Eigen::MatrixXd flat = Eigen::MatrixXd::Constant(50, 6, 3.5);
  const Klt still = fitKlt(flat);
  expectOrthonormalWithSigns(still);
  EXPECT_EQ(still.variance, Eigen::VectorXd::Zero(6));
  Eigen::MatrixXd z = flat;
  kltForward(still, z);
  EXPECT_EQ(z, Eigen::MatrixXd::Zero(50, 6));
  kltInverse(still, z);
  EXPECT_EQ(z, flat);

  // No rows, or zero weight: mean 0 and the identity.
  const Klt empty = fitKlt(Eigen::MatrixXd(0, 6));
  EXPECT_EQ(empty.basis, Eigen::MatrixXd::Identity(6, 6));
  EXPECT_EQ(empty.mean, Eigen::VectorXd::Zero(6));
  const Klt unweighted = fitKlt(x, std::vector<double>(4, 0.0));
  EXPECT_EQ(unweighted.basis, Eigen::MatrixXd::Identity(4, 4));
}

}  // namespace
}  // namespace surfelwave
