#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <numbers>

#include "surfelwave/prep.h"

namespace surfelwave {
namespace {

constexpr double kPi = std::numbers::pi;

// A small deterministic generator for jitter (splitmix64, 53-bit doubles in [0, 1)).
struct Jitter {
  uint64_t state;
  double next() {
    uint64_t z = (state += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return static_cast<double>((z ^ (z >> 31)) >> 11) * 0x1.0p-53;
  }
};

// Fibonacci points on the sphere of the given centre and radius.
SurfelSet spherePoints(std::size_t n, const Eigen::Vector3d& centre, double radius) {
  SurfelSet s;
  const double golden = kPi * (3.0 - std::sqrt(5.0));
  for (std::size_t i = 0; i < n; ++i) {
    const double z = 1.0 - (2.0 * i + 1.0) / n;
    const double r = std::sqrt(1.0 - z * z);
    s.position.push_back(centre + radius * Eigen::Vector3d(r * std::cos(golden * i), r * std::sin(golden * i), z));
  }
  return s;
}

// A jittered (u, v) grid on the torus with ring radius R and tube radius r around the z axis.
SurfelSet torusPoints(int ring, int tube, double R, double r) {
  SurfelSet s;
  Jitter jitter{5};
  for (int i = 0; i < ring; ++i)
    for (int j = 0; j < tube; ++j) {
      const double u = 2 * kPi * (i + 0.4 * jitter.next()) / ring;
      const double v = 2 * kPi * (j + 0.4 * jitter.next()) / tube;
      s.position.push_back(
          Eigen::Vector3d((R + r * std::cos(v)) * std::cos(u), (R + r * std::cos(v)) * std::sin(u), r * std::sin(v)));
    }
  return s;
}

SurfelSet squareGrid(int n, double h, const Eigen::Vector3d& origin) {
  SurfelSet s;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) s.position.push_back(origin + Eigen::Vector3d(i * h, j * h, 0.0));
  return s;
}

TEST(Normals, SpherePointsOutward) {
  const Eigen::Vector3d centre(0.3, -0.2, 0.5);
  SurfelSet s = spherePoints(4000, centre, 1.5);
  ASSERT_TRUE(estimateNormals(s).ok());
  ASSERT_EQ(s.normal.size(), s.size());
  double worst = 0;
  for (std::size_t i = 0; i < s.size(); ++i) {
    EXPECT_NEAR(s.normal[i].norm(), 1.0, 1e-12);
    worst = std::max(worst, (s.normal[i] - (s.position[i] - centre).normalized()).norm());
  }
  EXPECT_LT(worst, 0.02);
}

TEST(Normals, PlaneGridIsConsistentlyZ) {
  SurfelSet s = squareGrid(30, 0.1, Eigen::Vector3d(-1, 2, 0));
  Jitter jitter{11};
  for (Eigen::Vector3d& p : s.position) p += Eigen::Vector3d(0.03 * jitter.next(), 0.03 * jitter.next(), 0.0);
  ASSERT_TRUE(estimateNormals(s).ok());
  const double sign = s.normal[0].z() > 0 ? 1.0 : -1.0;
  for (std::size_t i = 0; i < s.size(); ++i) EXPECT_NEAR(s.normal[i].z(), sign, 1e-12) << i;
}

TEST(Normals, TorusOutwardFromTheTubeCentre) {
  const double R = 1.0, r = 0.35;
  SurfelSet s = torusPoints(160, 48, R, r);
  ASSERT_TRUE(estimateNormals(s).ok());
  double sum = 0;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const Eigen::Vector3d& p = s.position[i];
    const Eigen::Vector3d centre = R * Eigen::Vector3d(p.x(), p.y(), 0).normalized();
    const Eigen::Vector3d expected = (p - centre).normalized();
    // Outward everywhere, including the saddle-shaped inner side; PCA is biased by a few degrees there.
    EXPECT_GT(s.normal[i].dot(expected), 0.99) << i;
    sum += (s.normal[i] - expected).norm();
  }
  EXPECT_LT(sum / s.size(), 0.025);
}

TEST(Normals, DisconnectedPiecesEachOrientedAndDeterministic) {
  // Two spheres far apart: two components of the neighbour graph.
  SurfelSet s = spherePoints(800, Eigen::Vector3d(0, 0, 0), 1.0);
  const SurfelSet other = spherePoints(600, Eigen::Vector3d(10, 0, 3), 0.5);
  s.position.insert(s.position.end(), other.position.begin(), other.position.end());
  SurfelSet single = s;
  ASSERT_TRUE(estimateNormals(s).ok());
  for (std::size_t i = 0; i < s.size(); ++i) {
    const Eigen::Vector3d centre = i < 800 ? Eigen::Vector3d(0, 0, 0) : Eigen::Vector3d(10, 0, 3);
    EXPECT_GT(s.normal[i].dot(s.position[i] - centre), 0.0) << i;
  }
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  ASSERT_TRUE(estimateNormals(single).ok());
  omp_set_num_threads(threads);
  EXPECT_EQ(single.normal, s.normal);
}

TEST(Normals, RejectsTooFewPoints) {
  SurfelSet s;
  s.position = {{0, 0, 0}, {1, 0, 0}};
  EXPECT_EQ(estimateNormals(s).code(), ErrorCode::kInvalidArgument);
  EXPECT_FALSE(s.hasNormals());
}

TEST(Radii, SquareGridSixthNeighbour) {
  const double h = 0.3;
  const int n = 12;
  SurfelSet s = squareGrid(n, h, Eigen::Vector3d(1, 2, 3));
  ASSERT_TRUE(estimateRadii(s).ok());
  ASSERT_EQ(s.radius.size(), s.size());
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const bool edge_i = i == 0 || i == n - 1, edge_j = j == 0 || j == n - 1;
      // Interior: 4 at h, 4 at h√2. Edge: 3 at h, 2 at h√2, 3 at 2h. Corner: 2, 1, 2 at 2h, 2 at h√5.
      const double expected = edge_i && edge_j ? h * std::sqrt(5.0) : (edge_i || edge_j ? 2 * h : h * std::sqrt(2.0));
      EXPECT_NEAR(s.radius[j * n + i], expected, 1e-12) << i << "," << j;
    }
  EXPECT_NEAR(medianSpacing(s), h, 1e-12);

  RadiusOptions first;
  first.neighbours = 1;
  ASSERT_TRUE(estimateRadii(s, first).ok());
  for (double r : s.radius) EXPECT_NEAR(r, h, 1e-12);
}

TEST(Radii, FewPointsUseTheFarthest) {
  SurfelSet s;
  s.position = {{0, 0, 0}, {1, 0, 0}, {0, 3, 0}};
  ASSERT_TRUE(estimateRadii(s).ok());
  EXPECT_DOUBLE_EQ(s.radius[0], 3.0);
  EXPECT_DOUBLE_EQ(s.radius[1], std::sqrt(10.0));
  EXPECT_DOUBLE_EQ(s.radius[2], std::sqrt(10.0));
  EXPECT_DOUBLE_EQ(medianSpacing(s), 1.0);  // nearest: 1, 1, 3

  SurfelSet one;
  one.position = {{1, 2, 3}};
  EXPECT_EQ(estimateRadii(one).code(), ErrorCode::kInvalidArgument);
  EXPECT_EQ(medianSpacing(one), 0.0);
  EXPECT_EQ(medianSpacing(SurfelSet{}), 0.0);
}

TEST(Radii, MedianOfEvenCountAveragesTheMiddle) {
  SurfelSet s;
  s.position = {{0, 0, 0}, {1, 0, 0}, {10, 0, 0}, {13, 0, 0}};  // nearest: 1, 1, 3, 3
  EXPECT_DOUBLE_EQ(medianSpacing(s), 2.0);
}

TEST(Radii, CompleteAttributesFillsWhatIsMissing) {
  SurfelSet s = spherePoints(500, Eigen::Vector3d::Zero(), 1.0);
  ReadReport report;
  ASSERT_TRUE(completeAttributes(s, &report).ok());
  EXPECT_TRUE(s.hasNormals());
  EXPECT_TRUE(s.hasRadii());
  EXPECT_EQ(report.estimated, (std::vector<std::string>{"normal", "radius"}));

  SurfelSet t = spherePoints(500, Eigen::Vector3d::Zero(), 1.0);
  t.radius.assign(t.size(), 0.25);
  ReadReport only_normals;
  ASSERT_TRUE(completeAttributes(t, &only_normals).ok());
  EXPECT_EQ(only_normals.estimated, std::vector<std::string>{"normal"});
  EXPECT_EQ(t.radius, std::vector<double>(t.size(), 0.25));
  EXPECT_EQ(t.normal, s.normal);
}

TEST(Radii, LoadSurfelsFromSharedModels) {
  const std::string data = SURFELWAVE_SHARED_DATA;
  const std::string bunny = data + "/bunny/stanford-bunny.obj";
  const std::string chameleon = data + "/chameleon/chameleon4k.ply";
  if (!std::filesystem::exists(bunny) || !std::filesystem::exists(chameleon))
    GTEST_SKIP() << "shared models missing: " << bunny << ", " << chameleon;

  ReadReport report;
  Result<SurfelSet> b = loadSurfels(bunny, &report);
  ASSERT_TRUE(b.ok()) << b.status().toString();
  EXPECT_EQ(report.unreferenced_dropped, 1113u);  // PROVENANCE.md
  EXPECT_EQ(b->size(), 35947u - 1113u);
  EXPECT_TRUE(report.estimated.empty());
  EXPECT_TRUE(b->hasNormals() && b->hasRadii());

  ReadReport points;
  Result<SurfelSet> c = loadSurfels(chameleon, &points);
  ASSERT_TRUE(c.ok()) << c.status().toString();
  EXPECT_EQ(c->size(), 4594u);
  EXPECT_EQ(points.estimated, std::vector<std::string>{"radius"});
  EXPECT_TRUE(c->hasColors());

  Result<SurfelSet> missing = loadSurfels(data + "/no-such-model.ply");
  EXPECT_EQ(missing.status().code(), ErrorCode::kFileNotFound);
}

TEST(Splats, APlaneTakesItsOwnNormalOnTheSideGivenAndRadiiAtMostTheSixthNeighbour) {
  const double h = 0.3;
  const int n = 12;
  SurfelSet s = squareGrid(n, h, Eigen::Vector3d(1, 2, 3));
  // Normals across the plane, as a triangle spanning a gap gives them, on either side; radii
  // far too large (a gap's) or small.
  for (std::size_t i = 0; i < s.size(); ++i) {
    s.normal.push_back(i % 3 == 0 ? Eigen::Vector3d(0.9, 0.3, -0.2).normalized() : Eigen::Vector3d(-0.5, 0.8, 0.1).normalized());
    s.radius.push_back(i % 2 == 0 ? 10.0 : 0.1);
  }
  ASSERT_TRUE(fitSplatsToNeighbours(s).ok());
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const std::size_t k = std::size_t(j * n + i);
      const double side = k % 3 == 0 ? -1.0 : 1.0;
      EXPECT_NEAR(s.normal[k].x(), 0.0, 1e-12) << i << "," << j;
      EXPECT_NEAR(s.normal[k].y(), 0.0, 1e-12) << i << "," << j;
      EXPECT_NEAR(s.normal[k].z(), side, 1e-12) << i << "," << j;
      const bool edge_i = i == 0 || i == n - 1, edge_j = j == 0 || j == n - 1;
      const double sixth = edge_i && edge_j ? h * std::sqrt(5.0) : (edge_i || edge_j ? 2 * h : h * std::sqrt(2.0));
      EXPECT_NEAR(s.radius[k], k % 2 == 0 ? sixth : 0.1, 1e-12) << i << "," << j;
    }
}

TEST(Splats, NeighboursOnALineKeepTheGivenNormal) {
  SurfelSet s;
  for (int i = 0; i < 10; ++i) {
    s.position.push_back(Eigen::Vector3d(0.5 * i, 0.0, 1.0));
    s.normal.push_back(Eigen::Vector3d(0.0, 0.6, 0.8));
    s.radius.push_back(5.0);
  }
  ASSERT_TRUE(fitSplatsToNeighbours(s).ok());
  for (int i = 0; i < 10; ++i) {
    EXPECT_EQ(s.normal[std::size_t(i)], Eigen::Vector3d(0.0, 0.6, 0.8));
    EXPECT_LT(s.radius[std::size_t(i)], 5.0);  // the sixth neighbour along the line is at most 4.5 away
  }
  SurfelSet bare;
  bare.position = s.position;
  EXPECT_EQ(fitSplatsToNeighbours(bare).code(), ErrorCode::kInvalidArgument);
  SplatFitOptions too_few;
  too_few.normal_neighbours = 2;
  EXPECT_EQ(fitSplatsToNeighbours(s, too_few).code(), ErrorCode::kInvalidArgument);
  s.position[3].y() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(fitSplatsToNeighbours(s).code(), ErrorCode::kInvalidArgument);
}

}  // namespace
}  // namespace surfelwave
