#include "sphere/resample.h"

#include <gtest/gtest.h>
#include <omp.h>

#include <Eigen/QR>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "util/random.h"
#include "util/sphere_math.h"

namespace surfelwave {
namespace {

// ---- Inputs ----

std::vector<Eigen::Vector2d> randomSquare(std::size_t count, uint64_t stream, double lo = 0.0, double hi = 1.0) {
  std::vector<Eigen::Vector2d> p(count);
  for (std::size_t k = 0; k < count; ++k)
    p[k] = Eigen::Vector2d(lo + (hi - lo) * uniformAt(stream, 2 * k), lo + (hi - lo) * uniformAt(stream, 2 * k + 1));
  return p;
}

Eigen::Vector3d randomUnit(uint64_t stream, uint64_t k) {
  const double z = 2.0 * uniformAt(stream, 2 * k) - 1.0, phi = 2.0 * M_PI * uniformAt(stream, 2 * k + 1);
  const double r = std::sqrt(1.0 - z * z);
  return {r * std::cos(phi), r * std::sin(phi), z};
}

std::vector<Eigen::Vector3d> randomSphere(std::size_t count, uint64_t stream) {
  std::vector<Eigen::Vector3d> p(count);
  for (std::size_t k = 0; k < count; ++k) p[k] = randomUnit(stream, k);
  return p;
}

// Fibonacci points moved by up to `amount` of the mean spacing in a random tangent direction.
std::vector<Eigen::Vector3d> jitteredFibonacci(std::size_t count, double amount, uint64_t stream) {
  std::vector<Eigen::Vector3d> p = fibonacciSphere(count);
  const double spacing = std::sqrt(4.0 * M_PI / static_cast<double>(count));
  for (std::size_t k = 0; k < count; ++k) {
    Eigen::Vector3d e1, e2;
    tangentBasis(p[k], e1, e2);
    const double angle = 2.0 * M_PI * uniformAt(stream, 2 * k), length = amount * spacing * uniformAt(stream, 2 * k + 1);
    p[k] = (p[k] + length * (std::cos(angle) * e1 + std::sin(angle) * e2)).normalized();
  }
  return p;
}

double quadratic(const Eigen::Vector2d& p) {
  const double x = p.x(), y = p.y();
  return 1.0 + 2.0 * x - 3.0 * y + 0.5 * x * x - 1.5 * x * y + 2.0 * y * y;
}
double quadratic2(const Eigen::Vector2d& p) { return -0.25 * p.x() * p.x() + p.y() * p.y() + 0.75 * p.x() * p.y(); }

// Smooth test functions on S²: a degree-2 polynomial and a non-polynomial one.
double sphereQuadratic(const Eigen::Vector3d& p) { return p.x() * p.y() + p.z() * p.z(); }
double sphereSmooth(const Eigen::Vector3d& p) { return std::exp(p.x()) * std::sin(2.0 * p.y()) + p.z(); }

template <class Point, class... F>
Eigen::MatrixXd sample(const std::vector<Point>& points, F... functions) {
  Eigen::MatrixXd v(static_cast<Eigen::Index>(points.size()), static_cast<Eigen::Index>(sizeof...(F)));
  for (std::size_t i = 0; i < points.size(); ++i) {
    Eigen::Index c = 0;
    ((v(static_cast<Eigen::Index>(i), c++) = functions(points[i])), ...);
  }
  return v;
}

bool bitEqual(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() &&
         std::equal(a.data(), a.data() + a.size(), b.data(), [](double x, double y) { return x == y; });
}

struct Errors {
  double max = 0.0, rms = 0.0;
};
Errors errorsOf(const Eigen::MatrixXd& got, const Eigen::MatrixXd& want) {
  const Eigen::MatrixXd d = got - want;
  return {d.cwiseAbs().maxCoeff(), std::sqrt(d.squaredNorm() / static_cast<double>(d.size()))};
}

// The definition of §3.1 evaluated naively, O(N) per target with a dense QR per node: R_k the
// distance to the NW-th nearest other node, ρ_k = 1.1 × the NQ-th (capped at `max_rho`), rows
// weighted by (ρ − d)_+ / (ρ d), every node whose R_k holds the target summed. `chart(y, p)` gives
// the local coordinates of p at node y. Each Q_k − f_k is scaled down to at most 4 × the largest
// ‖f_i − f_k‖ of its fit nodes. For node sets that need neither damping nor the fallback.
template <class Point, class Distance, class Chart>
Eigen::MatrixXd naiveFrankeNielson(const std::vector<Point>& nodes, const Eigen::MatrixXd& values,
                                   const std::vector<Point>& targets, Distance distance, Chart chart,
                                   double max_rho) {
  const int nq = 13, nw = 19;
  const auto n = static_cast<Eigen::Index>(nodes.size());
  std::vector<double> radius(nodes.size());
  std::vector<Eigen::MatrixXd> coefficients(nodes.size());  // 5 × C
  std::vector<double> bound(nodes.size());
  for (Eigen::Index k = 0; k < n; ++k) {
    std::vector<std::pair<double, Eigen::Index>> by_distance;
    for (Eigen::Index i = 0; i < n; ++i)
      if (i != k) by_distance.emplace_back(distance(nodes[k], nodes[i]), i);
    std::sort(by_distance.begin(), by_distance.end());
    radius[k] = by_distance[nw - 1].first;
    const double rho = std::min(1.1 * by_distance[nq - 1].first, max_rho);
    Eigen::MatrixXd a(nq, 5), b(nq, values.cols());
    for (int r = 0; r < nq; ++r) {
      const auto [d, i] = by_distance[r];
      const double w = std::max(rho - d, 0.0) / (rho * d);
      const Eigen::Vector2d uv = chart(nodes[k], nodes[i]);
      a.row(r) << uv.x(), uv.y(), uv.x() * uv.x(), uv.x() * uv.y(), uv.y() * uv.y();
      a.row(r) *= w;
      b.row(r) = w * (values.row(i) - values.row(k));
      bound[k] = std::max(bound[k], 4.0 * (values.row(i) - values.row(k)).norm());
    }
    coefficients[k] = a.householderQr().solve(b);
  }
  Eigen::MatrixXd out(static_cast<Eigen::Index>(targets.size()), values.cols());
  for (std::size_t t = 0; t < targets.size(); ++t) {
    double sum_w = 0.0;
    Eigen::RowVectorXd sum = Eigen::RowVectorXd::Zero(values.cols());
    for (Eigen::Index k = 0; k < n; ++k) {
      const double d = distance(targets[t], nodes[k]);
      if (d >= radius[k]) continue;
      const double w = std::pow((radius[k] - d) / (radius[k] * d), 2);
      const Eigen::Vector2d uv = chart(nodes[k], targets[t]);
      Eigen::Matrix<double, 1, 5> basis;
      basis << uv.x(), uv.y(), uv.x() * uv.x(), uv.x() * uv.y(), uv.y() * uv.y();
      Eigen::RowVectorXd delta = basis * coefficients[k];
      if (delta.norm() > bound[k]) delta *= bound[k] / delta.norm();
      sum += w * (values.row(k) + delta);
      sum_w += w;
    }
    out.row(static_cast<Eigen::Index>(t)) = sum / sum_w;
  }
  return out;
}

// ---- The planar definition (§3.1) ----

TEST(FrankeNielsonPlanar, ReproducesQuadraticsAtRandomTargetsInsideTheHull) {
  for (const auto& [lo, hi] : {std::pair{0.0, 1.0}, std::pair{1000.0, 1000.01}, std::pair{-300.0, 500.0}}) {
    const std::vector<Eigen::Vector2d> nodes = randomSquare(800, 1, lo, hi);
    // Targets in the middle 80 % of the square: inside the hull of 800 random nodes.
    const std::vector<Eigen::Vector2d> targets = randomSquare(3000, 2, lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo));
    // Polynomials in coordinates relative to the square, so that the values are of order 1.
    auto f1 = [&](const Eigen::Vector2d& p) { return quadratic((p.array() - lo) / (hi - lo)); };
    auto f2 = [&](const Eigen::Vector2d& p) { return quadratic2((p.array() - lo) / (hi - lo)); };
    ResampleReport report;
    Result<Eigen::MatrixXd> got = frankeNielsonPlanar(nodes, sample(nodes, f1, f2), targets, {}, &report);
    ASSERT_TRUE(got.ok()) << got.status().toString();
    EXPECT_EQ(report.ill_conditioned_nodes, 0u);
    EXPECT_EQ(report.fallback_targets, 0u);
    EXPECT_EQ(report.targets, targets.size());
    EXPECT_LT(errorsOf(*got, sample(targets, f1, f2)).max, 1e-9) << "square [" << lo << ", " << hi << "]";
  }
}

TEST(FrankeNielsonPlanar, ReproducesQuadraticsOnARegularGridWithTiedDistances) {
  std::vector<Eigen::Vector2d> nodes;
  for (int y = 0; y < 25; ++y)
    for (int x = 0; x < 25; ++x) nodes.emplace_back(x / 24.0, y / 24.0);
  const std::vector<Eigen::Vector2d> targets = randomSquare(2000, 3);  // the hull is the whole square
  ResampleReport report;
  Result<Eigen::MatrixXd> got = frankeNielsonPlanar(nodes, sample(nodes, quadratic), targets, {}, &report);
  ASSERT_TRUE(got.ok()) << got.status().toString();
  EXPECT_EQ(report.ill_conditioned_nodes, 0u);
  EXPECT_LT(errorsOf(*got, sample(targets, quadratic)).max, 1e-9);
}

TEST(FrankeNielsonPlanar, InterpolatesAtTheNodesAndIsContinuousThere) {
  const std::vector<Eigen::Vector2d> nodes = randomSquare(500, 4);
  auto f = [](const Eigen::Vector2d& p) { return std::sin(3.0 * p.x()) * std::cos(2.0 * p.y()); };
  const Eigen::MatrixXd values = sample(nodes, f);
  Result<Eigen::MatrixXd> at = frankeNielsonPlanar(nodes, values, nodes);
  ASSERT_TRUE(at.ok());
  EXPECT_LT((*at - values).cwiseAbs().maxCoeff(), 1e-12);
  // 1e-7 away the interpolant differs from the nodal value by about |∇F| · 1e-7, not more.
  std::vector<Eigen::Vector2d> near = nodes;
  for (auto& p : near) p += Eigen::Vector2d(6e-8, -8e-8);
  Result<Eigen::MatrixXd> close = frankeNielsonPlanar(nodes, values, near);
  ASSERT_TRUE(close.ok());
  EXPECT_LT((*close - values).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_GT((*close - values).cwiseAbs().maxCoeff(), 0.0);
}

TEST(FrankeNielsonPlanar, CollinearNodesAreDampedAndStillReproduceLinearData) {
  std::vector<Eigen::Vector2d> nodes;
  for (int i = 0; i < 60; ++i) nodes.emplace_back(i / 59.0, 0.0);
  auto f = [](const Eigen::Vector2d& p) { return 3.0 * p.x() + 1.0; };
  std::vector<Eigen::Vector2d> on_line, off_line;
  for (int i = 0; i < 200; ++i) {
    on_line.emplace_back((i + 0.5) / 200.0, 0.0);
    off_line.emplace_back((i + 0.5) / 200.0, 0.01);
  }
  ResampleReport report;
  Result<Eigen::MatrixXd> got = frankeNielsonPlanar(nodes, sample(nodes, f), on_line, {}, &report);
  ASSERT_TRUE(got.ok());
  EXPECT_EQ(report.ill_conditioned_nodes, nodes.size());  // every fit is rank 1 in (u, v)
  EXPECT_LT(errorsOf(*got, sample(on_line, f)).max, 1e-9);
  Result<Eigen::MatrixXd> beside = frankeNielsonPlanar(nodes, sample(nodes, f), off_line);
  ASSERT_TRUE(beside.ok());
  EXPECT_TRUE(beside->allFinite());
  EXPECT_LT(errorsOf(*beside, sample(on_line, f)).max, 1e-9);  // damped: no spurious v terms
}

TEST(FrankeNielsonPlanar, EqualsTheNaiveDefinitionOnNonUniformNodes) {
  // Dense in the lower-left quarter, sparse elsewhere.
  std::vector<Eigen::Vector2d> nodes = randomSquare(300, 21, 0.0, 0.5);
  for (const Eigen::Vector2d& p : randomSquare(200, 22)) nodes.push_back(p);
  auto f = [](const Eigen::Vector2d& p) { return std::exp(p.x()) * std::cos(4.0 * p.y()); };
  const std::vector<Eigen::Vector2d> targets = randomSquare(1000, 23, 0.05, 0.95);
  ResampleReport report;
  Result<Eigen::MatrixXd> got = frankeNielsonPlanar(nodes, sample(nodes, f, quadratic), targets, {}, &report);
  ASSERT_TRUE(got.ok());
  ASSERT_EQ(report.ill_conditioned_nodes, 0u);
  ASSERT_EQ(report.fallback_targets, 0u);
  const Eigen::MatrixXd naive = naiveFrankeNielson(
      nodes, sample(nodes, f, quadratic), targets, [](const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return (a - b).norm(); },
      [](const Eigen::Vector2d& y, const Eigen::Vector2d& p) { return Eigen::Vector2d(p - y); },
      std::numeric_limits<double>::infinity());
  EXPECT_LT((*got - naive).cwiseAbs().maxCoeff(), 1e-11);
}

// ---- On the sphere (§3.2) ----

TEST(ResampleOnSphere, InterpolatesAtTheNodes) {
  const std::vector<Eigen::Vector3d> nodes = randomSphere(3000, 5);
  const Eigen::MatrixXd values = sample(nodes, sphereSmooth, sphereQuadratic);
  ResampleReport report;
  Result<Eigen::MatrixXd> at = resampleOnSphere(nodes, values, nodes, {}, &report);
  ASSERT_TRUE(at.ok()) << at.status().toString();
  EXPECT_TRUE(bitEqual(*at, values));
  EXPECT_EQ(report.fallback_targets, 0u);
  // Within 1e-12 counts as at the node; the targets stay unit vectors to rounding.
  std::vector<Eigen::Vector3d> moved = nodes;
  for (auto& p : moved) {
    Eigen::Vector3d e1, e2;
    tangentBasis(p, e1, e2);
    p = (p + 5e-13 * e1).normalized();
  }
  Result<Eigen::MatrixXd> near = resampleOnSphere(nodes, values, moved);
  ASSERT_TRUE(near.ok());
  EXPECT_TRUE(bitEqual(*near, values));
}

TEST(ResampleOnSphere, EqualsTheNaiveDefinition) {
  // Uneven nodes: a dense band around the equator and sparse caps.
  std::vector<Eigen::Vector3d> nodes;
  for (const Eigen::Vector3d& p : randomSphere(3000, 24))
    if (std::abs(p.z()) < 0.3 || nodes.size() % 4 == 0) nodes.push_back(p);
  const std::vector<Eigen::Vector3d> targets = randomSphere(1500, 25);
  const Eigen::MatrixXd values = sample(nodes, sphereSmooth, sphereQuadratic);
  ResampleReport report;
  Result<Eigen::MatrixXd> got = resampleOnSphere(nodes, values, targets, {}, &report);
  ASSERT_TRUE(got.ok());
  ASSERT_EQ(report.ill_conditioned_nodes, 0u);
  ASSERT_EQ(report.fallback_targets, 0u);
  // The gnomonic chart in any tangent basis: the quadratic space, and so Q_k(v), does not depend on it.
  auto gnomonic = [](const Eigen::Vector3d& y, const Eigen::Vector3d& p) {
    const Eigen::Vector3d e1 = y.unitOrthogonal(), e2 = y.cross(e1), g = p / p.dot(y) - y;
    return Eigen::Vector2d(g.dot(e1), g.dot(e2));
  };
  const Eigen::MatrixXd naive = naiveFrankeNielson(
      nodes, values, targets, [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) { return (a - b).norm(); }, gnomonic,
      1.0);
  EXPECT_LT((*got - naive).cwiseAbs().maxCoeff(), 1e-11);
}

// Quadrupling the node count halves the spacing h; a third-order method divides the error by 8.
TEST(ResampleOnSphere, ErrorFallsThirdOrderWithTheSpacing) {
  std::vector<Eigen::Vector3d> random_targets = randomSphere(4000, 6);
  const std::vector<Eigen::Vector3d> grid_targets = fibonacciSphere(2562);
  const std::size_t counts[] = {1500, 6000, 24000, 96000};
  for (const bool jittered : {false, true}) {
    std::vector<Errors> random_errors, grid_errors;
    for (const std::size_t count : counts) {
      const std::vector<Eigen::Vector3d> nodes = jittered ? jitteredFibonacci(count, 0.5, 7) : randomSphere(count, 8);
      const Eigen::MatrixXd values = sample(nodes, sphereQuadratic, sphereSmooth);
      ResampleReport report;
      Result<Eigen::MatrixXd> a = resampleOnSphere(nodes, values, random_targets, {}, &report);
      ASSERT_TRUE(a.ok());
      EXPECT_EQ(report.fallback_targets, 0u);
      Result<Eigen::MatrixXd> b = resampleOnSphere(nodes, values, grid_targets);
      ASSERT_TRUE(b.ok());
      random_errors.push_back(errorsOf(*a, sample(random_targets, sphereQuadratic, sphereSmooth)));
      grid_errors.push_back(errorsOf(*b, sample(grid_targets, sphereQuadratic, sphereSmooth)));
    }
    for (std::size_t i = 0; i + 1 < std::size(counts); ++i)
      for (const auto* errors : {&random_errors, &grid_errors}) {
        const double rate_rms = std::log2((*errors)[i].rms / (*errors)[i + 1].rms);
        const double rate_max = std::log2((*errors)[i].max / (*errors)[i + 1].max);
        std::printf("%s nodes %6zu -> %6zu, %s targets: rms %.3e -> %.3e (order %.2f), max %.3e -> %.3e (order %.2f)\n",
                    jittered ? "fibonacci" : "random   ", counts[i], counts[i + 1],
                    errors == &random_errors ? "random" : "grid  ", (*errors)[i].rms, (*errors)[i + 1].rms, rate_rms,
                    (*errors)[i].max, (*errors)[i + 1].max, rate_max);
        EXPECT_GT(rate_rms, 2.6);
        EXPECT_LT(rate_rms, 3.6);
        EXPECT_GT(rate_max, 2.0);
      }
    EXPECT_LT(random_errors.back().rms, 2e-6);
    EXPECT_LT(random_errors.back().max, 5e-5);
  }
}

TEST(ResampleOnSphere, ChannelsAreIndependentBitForBit) {
  const std::vector<Eigen::Vector3d> nodes = randomSphere(5000, 9), targets = randomSphere(3000, 10);
  auto third = [](const Eigen::Vector3d& p) { return 100.0 * p.x() - p.z() * p.z() * p.z(); };
  const Eigen::MatrixXd values = sample(nodes, sphereQuadratic, sphereSmooth, third);
  Result<Eigen::MatrixXd> all = resampleOnSphere(nodes, values, targets);
  ASSERT_TRUE(all.ok());
  for (Eigen::Index c = 0; c < 3; ++c) {
    Result<Eigen::MatrixXd> one = resampleOnSphere(nodes, values.col(c), targets);
    ASSERT_TRUE(one.ok());
    EXPECT_TRUE(bitEqual(*one, all->col(c))) << "channel " << c;
  }
}

TEST(ResampleOnSphere, CoverageFallbackFillsAHoleWithFiniteValues) {
  // Nodes on the upper hemisphere only; targets everywhere.
  std::vector<Eigen::Vector3d> nodes;
  for (const Eigen::Vector3d& p : randomSphere(8000, 11))
    if (p.z() > 0.0) nodes.push_back(p);
  const std::vector<Eigen::Vector3d> targets = fibonacciSphere(4000);
  std::size_t below = 0, lower_half = 0;
  for (const auto& t : targets) {
    below += t.z() < -0.3;  // the balls of the nodes at the rim reach a little past it
    lower_half += t.z() < 0.0;
  }
  ResampleReport report;
  const Eigen::MatrixXd values = sample(nodes, sphereQuadratic, sphereSmooth);
  Result<Eigen::MatrixXd> got = resampleOnSphere(nodes, values, targets, {}, &report);
  ASSERT_TRUE(got.ok());
  EXPECT_GE(report.fallback_targets, below);
  EXPECT_LE(report.fallback_targets, lower_half);
  EXPECT_TRUE(got->allFinite());
  // Deep in the hole (only fallback targets there) every value is a mean of nodal values, so it
  // lies within their range; elsewhere the overshoot limit bounds it by 4 × the local spread.
  for (Eigen::Index c = 0; c < values.cols(); ++c) {
    const double lo = values.col(c).minCoeff(), hi = values.col(c).maxCoeff();
    for (std::size_t t = 0; t < targets.size(); ++t) {
      if (targets[t].z() >= -0.5) continue;
      const double v = (*got)(static_cast<Eigen::Index>(t), c);
      EXPECT_GE(v, lo - 1e-12);
      EXPECT_LE(v, hi + 1e-12);
    }
  }
  EXPECT_LT(got->cwiseAbs().maxCoeff(), 20.0);
  // Covered targets keep their accuracy.
  double covered_error = 0.0;
  const Eigen::MatrixXd want = sample(targets, sphereQuadratic, sphereSmooth);
  for (std::size_t t = 0; t < targets.size(); ++t)
    if (targets[t].z() > 0.2)
      covered_error = std::max(covered_error, (got->row(static_cast<Eigen::Index>(t)) - want.row(static_cast<Eigen::Index>(t)))
                                                  .cwiseAbs()
                                                  .maxCoeff());
  EXPECT_LT(covered_error, 5e-3);  // as for 8,000 nodes on the whole sphere
  // A full node set needs no fallback.
  ResampleReport full;
  ASSERT_TRUE(resampleOnSphere(randomSphere(8000, 11), sample(randomSphere(8000, 11), sphereQuadratic), targets, {},
                               &full)
                  .ok());
  EXPECT_EQ(full.fallback_targets, 0u);
}

TEST(ResampleOnSphere, TheGeometryGateKeepsSheetsThatTheMapInterleavesApart) {
  // Longitude stripes alternate between two parallel sheets 10 apart: on the sphere they touch,
  // in 3-D they do not. Each node's value is its 3-D position.
  const std::vector<Eigen::Vector3d> nodes = randomSphere(6000, 21), targets = fibonacciSphere(3000);
  Eigen::MatrixXd values(Eigen::Index(nodes.size()), 3);
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    const double longitude = std::atan2(nodes[i].y(), nodes[i].x()) + M_PI;
    const int sheet = int(std::floor(longitude / (2.0 * M_PI / 24.0))) % 2;
    values.row(Eigen::Index(i)) << nodes[i].x(), nodes[i].y(), 10.0 * sheet;
  }
  ResampleOptions gated;
  gated.geometry_gate = 4.0;
  Result<Eigen::MatrixXd> mixed = resampleOnSphere(nodes, values, targets, {}, nullptr);
  Result<Eigen::MatrixXd> apart = resampleOnSphere(nodes, values, targets, gated, nullptr);
  ASSERT_TRUE(mixed.ok() && apart.ok());
  std::size_t between_mixed = 0;
  for (Eigen::Index t = 0; t < apart->rows(); ++t) {
    const double z = (*apart)(t, 2);
    EXPECT_TRUE(std::abs(z) < 1e-9 || std::abs(z - 10.0) < 1e-9) << t << ": " << z;
    between_mixed += (*mixed)(t, 2) > 1.0 && (*mixed)(t, 2) < 9.0;
  }
  EXPECT_GT(between_mixed, 100u);  // without the gate the stripes' edges blend the sheets
}

TEST(ResampleOnSphere, StronglyNonUniformDensityNeedsNoFallback) {
  // 20,000 nodes in a 30° cap and 2,000 over the rest: densities 1 : 130.
  std::vector<Eigen::Vector3d> nodes;
  const double cap = std::cos(M_PI / 6.0);
  for (std::size_t k = 0; nodes.size() < 20000; ++k) {
    Eigen::Vector3d p = randomUnit(12, k);
    p.z() = cap + (1.0 - cap) * (0.5 * (p.z() + 1.0));  // z uniform in [cap, 1]: uniform on the cap
    const double r = std::sqrt(1.0 - p.z() * p.z()), s = std::hypot(p.x(), p.y());
    if (s > 0.0) nodes.emplace_back(p.x() * r / s, p.y() * r / s, p.z());
  }
  for (std::size_t k = 0; nodes.size() < 22000; ++k) {
    const Eigen::Vector3d p = randomUnit(13, k);
    if (p.z() < cap) nodes.push_back(p);
  }
  const std::vector<Eigen::Vector3d> targets = fibonacciSphere(20000);
  ResampleReport report;
  Result<Eigen::MatrixXd> got = resampleOnSphere(nodes, sample(nodes, sphereSmooth), targets, {}, &report);
  ASSERT_TRUE(got.ok());
  EXPECT_EQ(report.fallback_targets, 0u);
  const Eigen::MatrixXd want = sample(targets, sphereSmooth);
  double dense = 0.0, sparse = 0.0;
  for (std::size_t t = 0; t < targets.size(); ++t) {
    const double e = std::abs((*got)(static_cast<Eigen::Index>(t), 0) - want(static_cast<Eigen::Index>(t), 0));
    double& worst = targets[t].z() > cap + 0.02 ? dense : sparse;
    worst = std::max(worst, e);
  }
  std::printf("non-uniform: max error %.3e in the cap, %.3e elsewhere\n", dense, sparse);
  EXPECT_LT(dense, 1e-5);
  EXPECT_LT(sparse, 5e-2);
  // Continuous across the rim of the cap, where R_k jumps tenfold: a missed ball would show as a
  // step. Along a meridian through the rim in steps of 1e-5 rad, the increments stay those of a
  // smooth function.
  std::vector<Eigen::Vector3d> path;
  const double rim = M_PI / 6.0;
  for (int i = 0; i <= 20000; ++i) {
    const double theta = rim - 0.1 + 1e-5 * i;
    path.emplace_back(std::sin(theta) * std::cos(0.3), std::sin(theta) * std::sin(0.3), std::cos(theta));
  }
  Result<Eigen::MatrixXd> along = resampleOnSphere(nodes, sample(nodes, sphereSmooth), path);
  ASSERT_TRUE(along.ok());
  double steepest = 0.0;
  for (Eigen::Index i = 0; i + 1 < along->rows(); ++i)
    steepest = std::max(steepest, std::abs((*along)(i + 1, 0) - (*along)(i, 0)) / 1e-5);
  std::printf("non-uniform: steepest slope along the path %.2f\n", steepest);
  EXPECT_LT(steepest, 5.0);
}

TEST(ResampleOnSphere, CoincidentNodesAreDroppedInFavourOfTheFirst) {
  const std::vector<Eigen::Vector3d> nodes = randomSphere(2000, 14), targets = randomSphere(1000, 15);
  const Eigen::MatrixXd values = sample(nodes, sphereSmooth);
  std::vector<Eigen::Vector3d> doubled = nodes;
  Eigen::MatrixXd doubled_values(values.rows() + 3, 1);
  doubled_values << values, -5.0, 7.0, 9.0;
  doubled.push_back(nodes[17]);
  doubled.push_back(nodes[400]);
  doubled.push_back(nodes[17]);
  ResampleReport report;
  Result<Eigen::MatrixXd> reference = resampleOnSphere(nodes, values, targets);
  Result<Eigen::MatrixXd> got = resampleOnSphere(doubled, doubled_values, targets, {}, &report);
  ASSERT_TRUE(reference.ok() && got.ok());
  EXPECT_EQ(report.coincident_nodes, 3u);
  EXPECT_TRUE(bitEqual(*got, *reference));
  Result<Eigen::MatrixXd> at = resampleOnSphere(doubled, doubled_values, {nodes[17], nodes[400]});
  ASSERT_TRUE(at.ok());
  EXPECT_EQ((*at)(0, 0), values(17, 0));
  EXPECT_EQ((*at)(1, 0), values(400, 0));
}

TEST(ResampleOnSphere, SameBitsForOneAndTwoThreads) {
  const std::vector<Eigen::Vector3d> nodes = jitteredFibonacci(40000, 0.8, 16), targets = randomSphere(30000, 17);
  auto f3 = [](const Eigen::Vector3d& p) { return p.x(); };
  auto f4 = [](const Eigen::Vector3d& p) { return std::cos(5.0 * p.y()); };
  auto f5 = [](const Eigen::Vector3d& p) { return p.y() * p.z(); };
  auto f6 = [](const Eigen::Vector3d& p) { return std::tanh(3.0 * p.z()); };
  const Eigen::MatrixXd values = sample(nodes, sphereQuadratic, sphereSmooth, f3, f4, f5, f6);
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  ResampleReport r1, r2;
  Result<Eigen::MatrixXd> one = resampleOnSphere(nodes, values, targets, {}, &r1);
  omp_set_num_threads(2);
  Result<Eigen::MatrixXd> two = resampleOnSphere(nodes, values, targets, {}, &r2);
  omp_set_num_threads(threads);
  ASSERT_TRUE(one.ok() && two.ok());
  EXPECT_TRUE(bitEqual(*one, *two));
  EXPECT_EQ(r1.ill_conditioned_nodes, r2.ill_conditioned_nodes);
  EXPECT_EQ(r1.fallback_targets, r2.fallback_targets);
}

// The size of the paper's Igea: 134,345 surfels onto the level-7 grid (163,842 vertices), 6 channels.
TEST(ResampleOnSphere, IgeaSizedSignalOntoALevelSevenGrid) {
  const std::vector<Eigen::Vector3d> nodes = jitteredFibonacci(134345, 0.8, 18), targets = fibonacciSphere(163842);
  auto f3 = [](const Eigen::Vector3d& p) { return p.x(); };
  auto f4 = [](const Eigen::Vector3d& p) { return std::cos(5.0 * p.y()); };
  auto f5 = [](const Eigen::Vector3d& p) { return p.y() * p.z(); };
  auto f6 = [](const Eigen::Vector3d& p) { return std::tanh(3.0 * p.z()); };
  const Eigen::MatrixXd values = sample(nodes, sphereQuadratic, sphereSmooth, f3, f4, f5, f6);
  ResampleReport report;
  Result<Eigen::MatrixXd> got = resampleOnSphere(nodes, values, targets, {}, &report);
  ASSERT_TRUE(got.ok());
  const Errors e = errorsOf(*got, sample(targets, sphereQuadratic, sphereSmooth, f3, f4, f5, f6));
  std::printf("134,345 nodes -> 163,842 targets x 6: %.1f ms (%d threads), max error %.2e, rms %.2e, %zu ill, %zu fallback\n",
              report.ms, omp_get_max_threads(), e.max, e.rms, report.ill_conditioned_nodes, report.fallback_targets);
  EXPECT_EQ(report.fallback_targets, 0u);
  EXPECT_EQ(report.ill_conditioned_nodes, 0u);
  EXPECT_LT(e.max, 1e-4);
  EXPECT_LT(e.rms, 2e-6);
}

TEST(ResampleOnSphere, RejectsBadInputWithAMessage) {
  const std::vector<Eigen::Vector3d> nodes = randomSphere(100, 19), targets = randomSphere(10, 20);
  const Eigen::MatrixXd values = sample(nodes, sphereQuadratic);
  auto expectInvalid = [](const Result<Eigen::MatrixXd>& r, const std::string& fragment) {
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.status().code(), ErrorCode::kInvalidArgument);
    EXPECT_NE(r.status().message().find(fragment), std::string::npos) << r.status().message();
  };
  const std::vector<Eigen::Vector3d> few(nodes.begin(), nodes.begin() + 13);
  expectInvalid(resampleOnSphere(few, values.topRows(13), targets), "fewer than NQ + 1 = 14");
  expectInvalid(resampleOnSphere(nodes, values.topRows(99), targets), "99 rows for 100 nodes");
  expectInvalid(resampleOnSphere(nodes, Eigen::MatrixXd(100, 0), targets), "no channels");
  std::vector<Eigen::Vector3d> bad = nodes;
  bad[3] *= 1.01;
  expectInvalid(resampleOnSphere(bad, values, targets), "node 3 is not a unit vector");
  bad = targets;
  bad[5].x() = std::numeric_limits<double>::quiet_NaN();
  expectInvalid(resampleOnSphere(nodes, values, bad), "target 5 is not finite");
  Eigen::MatrixXd bad_values = values;
  bad_values(42, 0) = std::numeric_limits<double>::infinity();
  expectInvalid(resampleOnSphere(nodes, bad_values, targets), "value (42, 0) is not finite");
  ResampleOptions options;
  options.nodal_neighbours = 4;
  expectInvalid(resampleOnSphere(nodes, values, targets, options), "nodal_neighbours = 4");
  options = {};
  options.weight_neighbours = 0;
  expectInvalid(resampleOnSphere(nodes, values, targets, options), "weight_neighbours = 0");
  // All but 10 nodes the same point: too few distinct nodes.
  std::vector<Eigen::Vector3d> same(nodes.begin(), nodes.begin() + 10);
  same.resize(nodes.size(), nodes[0]);
  expectInvalid(resampleOnSphere(same, values, targets), "10 distinct nodes (of 100)");
  const std::vector<Eigen::Vector2d> flat(10, Eigen::Vector2d(0.5, 0.5));
  expectInvalid(frankeNielsonPlanar(flat, Eigen::MatrixXd::Zero(10, 1), {}), "frankeNielsonPlanar: 10 nodes");
  // No targets is not an error.
  Result<Eigen::MatrixXd> none = resampleOnSphere(nodes, values, {});
  ASSERT_TRUE(none.ok());
  EXPECT_EQ(none->rows(), 0);
  EXPECT_EQ(none->cols(), 1);
}

}  // namespace
}  // namespace surfelwave
