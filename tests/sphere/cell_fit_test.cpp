#include "sphere/cell_fit.h"

#include <gtest/gtest.h>
#include <omp.h>

#include <Eigen/Geometry>
#include <cmath>
#include <vector>

#include "sphere/icosphere.h"

namespace surfelwave {
namespace {

// Each vertex's cell: the index of the vertex nearest to each surfel (lowest index on ties).
std::vector<std::size_t> cells(const std::vector<Eigen::Vector3d>& position, const std::vector<Eigen::Vector3d>& vertex) {
  std::vector<std::size_t> cell(position.size());
  for (std::size_t i = 0; i < position.size(); ++i) {
    double best = 1e300;
    for (std::size_t v = 0; v < vertex.size(); ++v) {
      const double d2 = (position[i] - vertex[v]).squaredNorm();
      if (d2 < best) best = d2, cell[i] = v;
    }
  }
  return cell;
}

// Surfels on the plane z = 0 facing +z, vertices 0.1 above it: every vertex drops onto the plane,
// by exactly 0.1, and moves in no other direction.
TEST(CellFit, VerticesAboveAPlaneDropOntoIt) {
  std::vector<Eigen::Vector3d> position, normal;
  for (int i = 0; i < 40; ++i)
    for (int j = 0; j < 40; ++j) {
      position.emplace_back(0.025 * i, 0.025 * j, 0.0);
      normal.emplace_back(0.0, 0.0, 1.0);
    }
  std::vector<Eigen::Vector3d> vertex;
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j) vertex.emplace_back(0.2 * i + 0.05, 0.2 * j + 0.03, 0.1);
  const std::vector<Eigen::Vector3d> before = vertex;
  CellFitReport report;
  fitVerticesToCells(position, normal, vertex, &report);
  EXPECT_EQ(report.moved, vertex.size());
  EXPECT_NEAR(report.rms_shift, 0.1, 1e-15);
  for (std::size_t v = 0; v < vertex.size(); ++v) {
    EXPECT_NEAR(vertex[v].z(), 0.0, 1e-15) << v;
    EXPECT_EQ(vertex[v].x(), before[v].x());
    EXPECT_EQ(vertex[v].y(), before[v].y());
  }
}

// Surfels spread evenly over the unit sphere (level 6 of the icosphere), vertices on it at level 2:
// each vertex moves inwards (a convex cell's surfels all lie below the vertex that samples it) onto
// its cell's least-squares plane, so the cell's mean offset along the moved direction is 0, by
// about the mean sag of a cap of the cell's area, R²/4 with πR² = 4π / 162.
TEST(CellFit, OnASphereEachVertexSinksToItsCellsMeanPlane) {
  const std::vector<Eigen::Vector3d>& position = Icosphere::get(6)->vertices();
  const std::vector<Eigen::Vector3d>& normal = position;
  std::vector<Eigen::Vector3d> vertex = Icosphere::get(2)->vertices();
  // Turned off the finer grid, which holds these vertices and points on their cells' borders.
  const Eigen::Matrix3d turn = Eigen::AngleAxisd(0.01, Eigen::Vector3d(1.0, 2.0, 3.0).normalized()).toRotationMatrix();
  for (Eigen::Vector3d& v : vertex) v = turn * v;
  const std::vector<Eigen::Vector3d> before = vertex;
  const std::vector<std::size_t> cell = cells(position, before);
  CellFitReport report;
  fitVerticesToCells(position, normal, vertex, &report);
  ASSERT_EQ(report.moved, vertex.size());
  const double sag = 4.0 / 162.0 / 4.0;
  EXPECT_NEAR(report.rms_shift, sag, 0.15 * sag);
  std::vector<double> offset(vertex.size(), 0.0);
  std::vector<int> count(vertex.size(), 0);
  for (std::size_t i = 0; i < position.size(); ++i) {
    const std::size_t v = cell[i];
    offset[v] += (position[i] - vertex[v]).dot((vertex[v] - before[v]).normalized());
    ++count[v];
  }
  for (std::size_t v = 0; v < vertex.size(); ++v) {
    EXPECT_LT(vertex[v].norm(), 1.0 - 0.5 * sag) << v;
    EXPECT_GT(vertex[v].norm(), 1.0 - 2.0 * sag) << v;
    EXPECT_NEAR((vertex[v] - before[v]).normalized().dot(-before[v]), 1.0, 1e-3) << v;  // straight in
    EXPECT_NEAR(offset[v] / count[v], 0.0, 1e-12) << v;
  }
}

// A cell holding both sides of a thin sheet (normals +z and −z in equal numbers) has no plane:
// its vertex stays. An empty cell's vertex stays too.
TEST(CellFit, AThinSheetsCellAndAnEmptyCellKeepTheirVertex) {
  std::vector<Eigen::Vector3d> position, normal;
  for (int i = 0; i < 10; ++i) {
    position.emplace_back(0.01 * i, 0.0, 0.001);
    normal.emplace_back(0.0, 0.0, 1.0);
    position.emplace_back(0.01 * i, 0.0, -0.001);
    normal.emplace_back(0.0, 0.0, -1.0);
  }
  std::vector<Eigen::Vector3d> vertex{{0.05, 0.0, 0.01}, {5.0, 5.0, 5.0}};
  const std::vector<Eigen::Vector3d> before = vertex;
  CellFitReport report;
  fitVerticesToCells(position, normal, vertex, &report);
  EXPECT_EQ(report.moved, 0u);
  EXPECT_EQ(vertex, before);
}

TEST(CellFit, TheSameBitsWhateverTheThreadCount) {
  const std::vector<Eigen::Vector3d>& position = Icosphere::get(6)->vertices();
  std::vector<Eigen::Vector3d> normal = position;
  for (std::size_t i = 0; i < normal.size(); ++i)  // tilted normals, so that the sums are not exact
    normal[i] = (normal[i] + 0.3 * Eigen::Vector3d(std::sin(double(i)), std::cos(3.0 * double(i)), 0.0)).normalized();
  const int threads = omp_get_max_threads();
  std::vector<Eigen::Vector3d> one = Icosphere::get(3)->vertices(), two = one;
  omp_set_num_threads(1);
  fitVerticesToCells(position, normal, one);
  omp_set_num_threads(2);
  fitVerticesToCells(position, normal, two);
  omp_set_num_threads(threads);
  EXPECT_EQ(one, two);
  EXPECT_NE(one, Icosphere::get(3)->vertices());
}

}  // namespace
}  // namespace surfelwave
