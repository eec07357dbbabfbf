#include "util/knn.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <random>
#include <utility>
#include <vector>

namespace surfelwave {
namespace {

std::vector<Eigen::Vector3d> randomPoints(std::size_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Eigen::Vector3d> p(n);
  for (auto& x : p) x = {u(rng), u(rng), u(rng)};
  return p;
}

// Indices sorted by distance to q, ties by index (the points below have no ties).
std::vector<uint32_t> bruteForce(const std::vector<Eigen::Vector3d>& p, const Eigen::Vector3d& q) {
  std::vector<uint32_t> order(p.size());
  for (uint32_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) {
    const double da = (p[a] - q).squaredNorm(), db = (p[b] - q).squaredNorm();
    return da < db || (da == db && a < b);
  });
  return order;
}

// The tree keeps the points in its leaf order internally; every answer is in the caller's indices.
TEST(PointKdTree, AnswersInTheCallersIndices) {
  const std::vector<Eigen::Vector3d> points = randomPoints(5000, 7);
  const PointKdTree tree(points);
  EXPECT_EQ(tree.size(), points.size());
  for (const Eigen::Vector3d& q : randomPoints(50, 8)) {
    const std::vector<uint32_t> expected = bruteForce(points, q);
    uint32_t index[8];
    double dist2[8];
    ASSERT_EQ(tree.knn(q, 8, index, dist2), 8u);
    for (int k = 0; k < 8; ++k) {
      EXPECT_EQ(index[k], expected[std::size_t(k)]);
      EXPECT_EQ(dist2[k], (points[index[k]] - q).squaredNorm());
    }
    std::vector<std::pair<uint32_t, double>> hits;
    const double r = 0.2;
    tree.radius(q, r, hits);
    std::vector<uint32_t> found;
    for (const auto& [i, d2] : hits) {
      EXPECT_EQ(d2, (points[i] - q).squaredNorm());
      found.push_back(i);
    }
    std::sort(found.begin(), found.end());
    std::vector<uint32_t> inside;
    for (uint32_t i = 0; i < points.size(); ++i)
      if ((points[i] - q).squaredNorm() < r * r) inside.push_back(i);
    EXPECT_EQ(found, inside);
  }
  // A caller's result set gets the caller's indices too: the nearest point with an even index.
  struct NearestEven {
    uint32_t best = UINT32_MAX;
    double best2 = 1e300;
    std::size_t size() const { return best == UINT32_MAX ? 0 : 1; }
    bool full() const { return true; }
    double worstDist() const { return best2; }
    bool addPoint(double d2, uint32_t i) {
      if (i % 2 == 0 && d2 < best2) {
        best = i;
        best2 = d2;
      }
      return true;
    }
  };
  const Eigen::Vector3d q(0.1, -0.2, 0.3);
  NearestEven even;
  tree.search(q, even);
  const std::vector<uint32_t> expected = bruteForce(points, q);
  EXPECT_EQ(even.best, *std::find_if(expected.begin(), expected.end(), [](uint32_t i) { return i % 2 == 0; }));
}

// A search that starts within a bound on the nearest distance gives knn's answer, ties included:
// the points below come in exact duplicates, so every query has two nearest points.
TEST(PointKdTree, ABoundedNearestSearchGivesTheSameAnswerAsKnn) {
  std::vector<Eigen::Vector3d> points = randomPoints(3000, 11);
  const std::size_t n = points.size();
  for (std::size_t i = 0; i < n; ++i) points.push_back(points[i]);
  const PointKdTree tree(points);
  int ties = 0;
  for (const Eigen::Vector3d& q : randomPoints(300, 12)) {
    uint32_t expected = 0;
    double expected2 = 0.0;
    tree.knn(q, 1, &expected, &expected2);
    const uint32_t twin = expected < n ? expected + uint32_t(n) : expected - uint32_t(n);
    ties += (points[twin] - q).squaredNorm() == expected2;
    for (double slack : {0.0, 1e-3, 0.1, 10.0}) {
      double dist2 = -1.0;
      EXPECT_EQ(tree.nearestWithin(q, expected2 + slack, &dist2), expected) << slack;
      EXPECT_EQ(dist2, expected2);
    }
    // A bound below the truth (a caller's mistake) still finds the nearest point.
    double dist2 = -1.0;
    EXPECT_EQ(tree.nearestWithin(q, 0.25 * expected2, &dist2), expected);
  }
  EXPECT_EQ(ties, 300);
}

}  // namespace
}  // namespace surfelwave
