#include "transform/spherical_wavelet.h"

#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include "util/random.h"

namespace surfelwave {
namespace {

Eigen::MatrixXd randomSignal(std::size_t rows, int cols, uint64_t seed) {
  Eigen::MatrixXd x(static_cast<Eigen::Index>(rows), cols);
  for (int c = 0; c < cols; ++c)
    for (std::size_t i = 0; i < rows; ++i) x(static_cast<Eigen::Index>(i), c) = 2.0 * uniformAt(seed + c, i) - 1.0;
  return x;
}

// Two smooth signals: a cubic polynomial in x, y, z (spherical harmonics of degree ≤ 3), and
// exp(0.8x + 0.3y)·cos(1.5z).
Eigen::MatrixXd smoothSignal(const Icosphere& sphere) {
  const auto& v = sphere.vertices();
  Eigen::MatrixXd f(static_cast<Eigen::Index>(v.size()), 2);
  for (std::size_t i = 0; i < v.size(); ++i) {
    const double x = v[i].x(), y = v[i].y(), z = v[i].z();
    f(static_cast<Eigen::Index>(i), 0) = 0.3 + x - 0.5 * y * z + 0.7 * x * x * z - 0.2 * y * y * y;
    f(static_cast<Eigen::Index>(i), 1) = std::exp(0.8 * x + 0.3 * y) * std::cos(1.5 * z);
  }
  return f;
}

// Max |value| over rows [begin, end) of all columns.
double maxAbs(const Eigen::MatrixXd& x, std::size_t begin, std::size_t end) {
  return x.middleRows(static_cast<Eigen::Index>(begin), static_cast<Eigen::Index>(end - begin)).cwiseAbs().maxCoeff();
}

TEST(SphericalWavelet, ForwardThenInverseReconstructsRandomSignals) {
  for (int level = 0; level <= 7; ++level) {
    const std::shared_ptr<const SphericalWavelet> w = SphericalWavelet::get(level);
    const Eigen::MatrixXd x = randomSignal(Icosphere::vertexCount(level), 3, 100 + level);
    Eigen::MatrixXd y = x;
    w->forward(y);
    if (level > 0) { EXPECT_GT((y - x).cwiseAbs().maxCoeff(), 0.1); }  // it did something
    w->inverse(y);
    EXPECT_LT((y - x).cwiseAbs().maxCoeff(), 1e-12) << "level " << level;
  }
  EXPECT_EQ(SphericalWavelet::get(4).get(), SphericalWavelet::get(4).get());
  EXPECT_EQ(&SphericalWavelet::get(4)->sphere(), Icosphere::get(4).get());
}

TEST(SphericalWavelet, IntegralsSumToFourPiAtEveryLevel) {
  for (int level : {0, 1, 5, 8}) {
    const std::shared_ptr<const SphericalWavelet> w = SphericalWavelet::get(level);
    for (int j = 0; j <= level; ++j) {
      const std::vector<double>& integral = w->integrals(j);
      ASSERT_EQ(integral.size(), Icosphere::vertexCount(j));
      long double sum = 0.0L;
      for (double i : integral) {
        ASSERT_GT(i, 0.0);
        sum += i;
      }
      EXPECT_NEAR(static_cast<double>(sum), 4.0 * M_PI, 1e-12) << "level " << j << " of " << level;
    }
    // The grid is nearly uniform: every finest integral within 25 % of 4π / V_J (level 0: exact).
    const double mean = 4.0 * M_PI / static_cast<double>(Icosphere::vertexCount(level));
    for (double i : w->integrals(level)) ASSERT_NEAR(i / mean, 1.0, level == 0 ? 1e-14 : 0.25);
  }
  // Level 0 of a level-0 sphere: the 12 vertices share 4π equally.
  EXPECT_NEAR(SphericalWavelet::get(0)->integrals(0)[5], 4.0 * M_PI / 12.0, 1e-15);
}

TEST(SphericalWavelet, ConstantsGiveZeroWaveletCoefficients) {
  for (int level : {1, 4, 7}) {
    const std::shared_ptr<const SphericalWavelet> w = SphericalWavelet::get(level);
    const std::size_t rows = Icosphere::vertexCount(level);
    Eigen::MatrixXd x(static_cast<Eigen::Index>(rows), 2);
    x.col(0).setConstant(1.0);
    x.col(1).setConstant(-3.25);
    w->forward(x);
    EXPECT_LT(maxAbs(x, 12, rows), 1e-13) << "level " << level;
    for (int i = 0; i < 12; ++i) {
      EXPECT_NEAR(x(i, 0), 1.0, 1e-13);
      EXPECT_NEAR(x(i, 1), -3.25, 1e-13);
    }
  }
}

TEST(SphericalWavelet, TheLiftedUpdatePreservesTheIntegralAcrossLevels) {
  const int level = 6;
  const std::shared_ptr<const SphericalWavelet> w = SphericalWavelet::get(level);
  const std::size_t rows = Icosphere::vertexCount(level);
  Eigen::MatrixXd f = randomSignal(rows, 2, 7);
  f.col(1) += smoothSignal(w->sphere()).col(0);
  const std::vector<double>& area = w->integrals(level);
  Eigen::MatrixXd c = f;
  w->forward(c);
  for (int col = 0; col < 2; ++col) {
    long double total = 0.0L, scale = 0.0L;
    for (std::size_t k = 0; k < rows; ++k) {
      total += area[k] * f(static_cast<Eigen::Index>(k), col);
      scale += area[k] * std::abs(f(static_cast<Eigen::Index>(k), col));
    }
    for (int t = 0; t <= level; ++t) {
      Eigen::MatrixXd coarse = c;
      w->inverse(coarse, t);
      // Rows ≥ V_t still hold their wavelet coefficients.
      const std::size_t vt = Icosphere::vertexCount(t);
      const Eigen::Index finer = static_cast<Eigen::Index>(rows - vt);
      ASSERT_TRUE(coarse.bottomRows(finer) == c.bottomRows(finer));
      long double sum = 0.0L;
      for (std::size_t k = 0; k < vt; ++k) sum += w->integrals(t)[k] * coarse(static_cast<Eigen::Index>(k), col);
      EXPECT_LT(std::abs(static_cast<double>((sum - total) / scale)), 1e-12) << "level " << t << " channel " << col;
    }
  }
}

// On the geodesic-midpoint icosphere the butterfly does not reproduce linear functions: its
// prediction of the grid's own vertex positions misses by an O(h) tangential offset (the grid is
// not locally an affine image of the regular lattice), so the coefficients of a smooth function
// decay like h in the maximum (×2 per level) and like h^1.5 in the mean square (×2.6–2.8), not
// like h² or better. These are the asserted rates.
TEST(SphericalWavelet, SmoothSignalsGiveDecayingCoefficients) {
  const int level = 7;
  const std::shared_ptr<const SphericalWavelet> w = SphericalWavelet::get(level);
  Eigen::MatrixXd c = smoothSignal(w->sphere());
  const double range = c.cwiseAbs().maxCoeff();
  w->forward(c);
  for (int col = 0; col < 2; ++col) {
    std::vector<double> peak, rms;
    for (int j = 0; j < level; ++j) {
      const Eigen::VectorXd band = c.col(col).segment(static_cast<Eigen::Index>(Icosphere::vertexCount(j)),
                                                      static_cast<Eigen::Index>(Icosphere::edgeCount(j)));
      peak.push_back(band.cwiseAbs().maxCoeff());
      rms.push_back(band.norm() / std::sqrt(static_cast<double>(band.size())));
    }
    for (int j = 0; j + 1 < level; ++j) {
      EXPECT_GT(peak[j] / peak[j + 1], 1.8) << "channel " << col << " levels " << j << "→" << j + 1;
      EXPECT_GT(rms[j] / rms[j + 1], 2.4) << "channel " << col << " levels " << j << "→" << j + 1;
    }
    // The finest coefficients are small against the signal: below 0.2 % of its range.
    EXPECT_LT(peak[level - 1], 2e-3 * range) << "channel " << col;
  }
}

// Interpolating detail of a wavelet band at level J − 1 is a Kronecker delta on the finest grid
// (nothing finer smooths it), so the finest band's discrete norm is larger than the halving rule
// gives: the ratio from band J − 2 to J − 1 is about 1.54; between coarser bands it is 1.9–2.2.
TEST(SphericalWavelet, BasisNormsHalvePerFinerLevel) {
  const int level = 7;
  const std::shared_ptr<const SphericalWavelet> w = SphericalWavelet::get(level);
  const std::vector<double>& norm = w->basisNorms();
  ASSERT_EQ(norm.size(), Icosphere::vertexCount(level));
  // One value per band.
  for (int band = 0; band <= level; ++band) {
    const std::size_t begin = band == 0 ? 0 : Icosphere::vertexCount(band - 1), end = Icosphere::vertexCount(band);
    for (std::size_t i = begin; i < end; ++i) ASSERT_EQ(norm[i], norm[begin]);
  }
  // The support shrinks 4× per level, so the L2 norm halves: base → level 0 → … → level J − 2.
  std::vector<double> band_norm{norm[0]};
  for (int j = 0; j < level; ++j) band_norm.push_back(norm[Icosphere::vertexCount(j)]);
  for (int b = 0; b + 1 < level; ++b) {
    const double ratio = band_norm[b] / band_norm[b + 1];
    EXPECT_GE(ratio, 1.7) << "bands " << b << "→" << b + 1;
    EXPECT_LE(ratio, 2.3) << "bands " << b << "→" << b + 1;
  }
  const double finest = band_norm[level - 1] / band_norm[level];
  EXPECT_GE(finest, 1.4);
  EXPECT_LE(finest, 1.7);
  // Base scaling function: about sqrt(I_0) ≈ sqrt(4π/12) (it is ≈ 1 near its vertex).
  EXPECT_GT(norm[0], 0.5 * std::sqrt(4.0 * M_PI / 12.0));
  EXPECT_LT(norm[0], 1.5 * std::sqrt(4.0 * M_PI / 12.0));
  // The norm is what the definition says: synthesise a unit coefficient of the level J − 2 band
  // far from the valence-5 vertices (another one than the measured function) and measure it.
  const std::size_t rows = Icosphere::vertexCount(level);
  const std::size_t begin = Icosphere::vertexCount(level - 2), end = Icosphere::vertexCount(level - 1);
  const auto& v = w->sphere().vertices();
  std::size_t generic = begin;
  double far = 0.0;
  for (std::size_t i = begin; i < end; i += 101) {
    double nearest = 1e9;
    for (int b = 0; b < 12; ++b) nearest = std::min(nearest, std::acos(std::min(1.0, v[i].dot(v[b]))));
    if (nearest > far) far = nearest, generic = i;
  }
  Eigen::MatrixXd unit = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(rows), 1);
  unit(static_cast<Eigen::Index>(generic), 0) = 1.0;
  w->inverse(unit);
  double sum = 0.0;
  for (std::size_t k = 0; k < rows; ++k) {
    const double f = unit(static_cast<Eigen::Index>(k), 0);
    sum += w->integrals(level)[k] * f * f;
  }
  EXPECT_NEAR(std::sqrt(sum) / norm[generic], 1.0, 0.05);
}

TEST(SphericalWavelet, ColumnsAreTransformedIndependently) {
  const int level = 5;
  const std::shared_ptr<const SphericalWavelet> w = SphericalWavelet::get(level);
  const Eigen::MatrixXd x = randomSignal(Icosphere::vertexCount(level), 6, 17);
  for (int cols : {5, 6}) {
    Eigen::MatrixXd together = x.leftCols(cols);
    w->forward(together);
    Eigen::MatrixXd back = together;
    w->inverse(back);
    for (int c = 0; c < cols; ++c) {
      Eigen::MatrixXd alone = x.col(c);
      w->forward(alone);
      ASSERT_TRUE(alone.col(0) == together.col(c)) << "column " << c << " of " << cols;
      w->inverse(alone);
      ASSERT_TRUE(alone.col(0) == back.col(c)) << "column " << c << " of " << cols;
    }
  }
}

TEST(SphericalWavelet, ResultsAreBitIdenticalForOneAndTwoThreads) {
  const int level = 7;
  const int saved = omp_get_max_threads();
  const Eigen::MatrixXd x = randomSignal(Icosphere::vertexCount(level), 3, 55);
  Eigen::MatrixXd y[2], z[2];
  std::vector<double> norms[2], integrals[2];
  for (int threads = 1; threads <= 2; ++threads) {
    omp_set_num_threads(threads);
    const SphericalWavelet w(Icosphere::get(level));
    y[threads - 1] = x;
    w.forward(y[threads - 1]);
    z[threads - 1] = y[threads - 1];
    w.inverse(z[threads - 1]);
    norms[threads - 1] = w.basisNorms();
    integrals[threads - 1] = w.integrals(level);
  }
  // Level 8: more of the transform's loops run in parallel.
  const std::shared_ptr<const SphericalWavelet> w8 = SphericalWavelet::get(8);
  const Eigen::MatrixXd x8 = randomSignal(Icosphere::vertexCount(8), 2, 56);
  Eigen::MatrixXd y8[2], z8[2];
  for (int threads = 1; threads <= 2; ++threads) {
    omp_set_num_threads(threads);
    y8[threads - 1] = x8;
    w8->forward(y8[threads - 1]);
    z8[threads - 1] = y8[threads - 1];
    w8->inverse(z8[threads - 1], 6);
  }
  omp_set_num_threads(saved);
  EXPECT_TRUE(y8[0] == y8[1]);
  EXPECT_TRUE(z8[0] == z8[1]);
  EXPECT_TRUE(y[0] == y[1]);
  EXPECT_TRUE(z[0] == z[1]);
  EXPECT_EQ(norms[0], norms[1]);
  EXPECT_EQ(integrals[0], integrals[1]);
}

TEST(SphericalWavelet, CoarseSynthesisOfASubdividedSignalIsInterpolating) {
  const int level = 6, coarse_level = 3;
  const std::shared_ptr<const SphericalWavelet> w = SphericalWavelet::get(level);
  const std::size_t rows = Icosphere::vertexCount(level), vt = Icosphere::vertexCount(coarse_level);
  // Coefficients with nothing finer than level `coarse_level`.
  Eigen::MatrixXd r = randomSignal(rows, 3, 91);
  r.bottomRows(static_cast<Eigen::Index>(rows - vt)).setZero();
  Eigen::MatrixXd coarse = r;
  w->inverse(coarse, coarse_level);
  Eigen::MatrixXd fine = r;
  w->inverse(fine);
  // With no finer detail, synthesis is butterfly subdivision: it keeps the coarse values.
  const Eigen::Index coarse_rows = static_cast<Eigen::Index>(vt);
  EXPECT_LT((fine.topRows(coarse_rows) - coarse.topRows(coarse_rows)).cwiseAbs().maxCoeff(), 1e-14);
  EXPECT_GT(maxAbs(fine, vt, rows), 0.1);
  // And the analysis of the subdivided signal has zero fine coefficients and the same coarse ones.
  Eigen::MatrixXd again = fine;
  w->forward(again);
  EXPECT_LT(maxAbs(again, vt, rows), 1e-13);
  EXPECT_LT((again - r).cwiseAbs().maxCoeff(), 1e-13);
  // Coarse synthesis of a general analysed signal stops where asked: to_level 0 changes nothing,
  // to_level J is the full inverse.
  Eigen::MatrixXd c = randomSignal(rows, 1, 3);
  w->forward(c);
  Eigen::MatrixXd none = c, full = c, all = c;
  w->inverse(none, 0);
  EXPECT_TRUE(none == c);
  w->inverse(full, level);
  w->inverse(all);
  EXPECT_TRUE(full == all);
}

// Skipped under AddressSanitizer (too slow and too large there).
#if !defined(__SANITIZE_ADDRESS__)
TEST(SphericalWavelet, LevelTenIcosphereAndTablesBuild) {
  const std::shared_ptr<const Icosphere> sphere = std::make_shared<const Icosphere>(10);
  const Icosphere& s = *sphere;
  ASSERT_EQ(s.vertices().size(), 10485762u);
  ASSERT_EQ(s.triangles(10).size(), 20971520u);
  ASSERT_EQ(s.stencils(9).size(), 7864320u);
  const auto& v = s.vertices();
  for (std::size_t i = 0; i < v.size(); i += 997) ASSERT_NEAR(v[i].norm(), 1.0, 1e-15);
  // Spot checks of the last level: stencils within V_9, the odd vertex the midpoint.
  const std::size_t v9 = Icosphere::vertexCount(9);
  const auto st = s.stencils(9);
  for (std::size_t k = 0; k < st.size(); k += 1009) {
    const OddVertexStencil& e = st[k];
    ASSERT_LT(std::max({e.v0, e.v1, e.f0, e.f1, e.w[0], e.w[1], e.w[2], e.w[3]}), static_cast<int32_t>(v9));
    ASSERT_LT((v[v9 + k] - (v[e.v0] + v[e.v1]).normalized()).norm(), 1e-15);
  }
  for (const auto& t : s.triangles(10))
    for (int32_t c : t) ASSERT_TRUE(c >= 0 && c < static_cast<int32_t>(v.size()));
  EXPECT_EQ(buildCoefficientTree(s).children.size(), v.size() - 12);

  const SphericalWavelet w(sphere);
  long double sum = 0.0L;
  for (double i : w.integrals(10)) sum += i;
  EXPECT_NEAR(static_cast<double>(sum), 4.0 * M_PI, 1e-11);
  const std::vector<double>& norm = w.basisNorms();
  const double ratio = norm[Icosphere::vertexCount(7)] / norm[Icosphere::vertexCount(8)];
  EXPECT_GE(ratio, 1.7);
  EXPECT_LE(ratio, 2.3);
  const double finest = norm[Icosphere::vertexCount(8)] / norm[Icosphere::vertexCount(9)];
  EXPECT_GE(finest, 1.4);
  EXPECT_LE(finest, 1.7);
  // One round trip on one channel.
  const Eigen::MatrixXd x = randomSignal(Icosphere::vertexCount(10), 1, 5);
  Eigen::MatrixXd y = x;
  w.forward(y);
  w.inverse(y);
  EXPECT_LT((y - x).cwiseAbs().maxCoeff(), 1e-12);
}
#endif

}  // namespace
}  // namespace surfelwave
