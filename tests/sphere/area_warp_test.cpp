#include "sphere/area_warp.h"

#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>

#include "sphere/icosphere.h"

namespace surfelwave {
namespace {

// The level-5 icosphere's vertices pushed towards the north pole by the radial projection from
// the interior point c = (0, 0, -shift): u ↦ normalize(u - c) is a homeomorphism of the sphere
// for |c| < 1 that crowds the points near the north pole. Every point carries the same area, so
// the area density is high there and low near the south pole.
std::vector<Eigen::Vector3d> crowded(double shift) {
  std::vector<Eigen::Vector3d> points = Icosphere::get(5)->vertices();
  for (Eigen::Vector3d& u : points) u = (u + Eigen::Vector3d(0.0, 0.0, shift)).normalized();
  return points;
}

// The flow on the level-4 grid (2,562 vertices, about 4 points per vertex), with larger steps.
AreaWarpOptions coarse(double length) {
  AreaWarpOptions options;
  options.grid_level = 4;
  options.max_step = 0.02 / 0.0700;  // h = 0.0700 at level 4
  options.smoothing = 0.1 / 0.0700;
  options.length = length;
  return options;
}

// The smallest signed volume u_a · (u_b × u_c) over the level-5 triangles, relative to the
// triangle's own volume on the icosphere: > 0 when no triangle's image turned over.
double smallestOrientation(const std::vector<Eigen::Vector3d>& points) {
  const auto grid = Icosphere::get(5);
  double smallest = 1e300;
  for (const auto& t : grid->triangles(5)) {
    const auto &a = points[std::size_t(t[0])], &b = points[std::size_t(t[1])], &c = points[std::size_t(t[2])];
    const auto &a0 = grid->vertices()[std::size_t(t[0])], &b0 = grid->vertices()[std::size_t(t[1])],
               &c0 = grid->vertices()[std::size_t(t[2])];
    smallest = std::min(smallest, a.dot(b.cross(c)) / a0.dot(b0.cross(c0)));
  }
  return smallest;
}

TEST(AreaWarp, EvensOutACrowdedSphereWithoutTurningATriangleOver) {
  std::vector<Eigen::Vector3d> points = crowded(0.6);
  const std::vector<double> area(points.size(), 1.0);
  ASSERT_GT(smallestOrientation(points), 0.0);
  AreaWarpReport report;
  // Flow time 1: the sphere's first harmonic of ρ decays as e^(-2t) under unit diffusion.
  warpToEvenArea(area, points, coarse(1.0), &report);
  EXPECT_GT(report.steps, 10);
  EXPECT_LT(report.steps, 100);  // it ran out of time, not of steps
  // (1.6 / 0.4)² = 16 between the densities at the poles before; the flow must take most of it out.
  EXPECT_GT(report.density_spread_before, 0.8);
  EXPECT_LT(report.density_spread_after, 0.5 * report.density_spread_before);
  EXPECT_GT(smallestOrientation(points), 0.0);
  for (const Eigen::Vector3d& u : points) EXPECT_NEAR(u.norm(), 1.0, 1e-12);
  // The crowd moved south: the mean height fell.
  double mean_z = 0.0;
  for (const Eigen::Vector3d& u : points) mean_z += u.z();
  const std::vector<Eigen::Vector3d> before = crowded(0.6);
  double mean_z_before = 0.0;
  for (const Eigen::Vector3d& u : before) mean_z_before += u.z();
  EXPECT_LT(mean_z, 0.5 * mean_z_before);
}

TEST(AreaWarp, LeavesAnEvenSpreadAlmostWhereItIs) {
  std::vector<Eigen::Vector3d> points = Icosphere::get(5)->vertices();
  const std::vector<Eigen::Vector3d> before = points;
  const std::vector<double> area(points.size(), 2.5);
  AreaWarpReport report;
  warpToEvenArea(area, points, coarse(0.3), &report);
  double farthest = 0.0;
  for (std::size_t i = 0; i < points.size(); ++i) farthest = std::max(farthest, (points[i] - before[i]).norm());
  // The icosphere's cells differ in area by some 20 % (the 12 pentagons): little to even out.
  EXPECT_LT(report.density_spread_before, 0.1);
  EXPECT_LE(report.density_spread_after, report.density_spread_before);
  EXPECT_LT(farthest, 0.04);
}

TEST(AreaWarp, ZeroStepsOrZeroAreaChangeNothing) {
  std::vector<Eigen::Vector3d> points = crowded(0.5);
  const std::vector<Eigen::Vector3d> before = points;
  AreaWarpOptions none;
  none.length = 0.0;
  warpToEvenArea(std::vector<double>(points.size(), 1.0), points, none);
  EXPECT_EQ(points, before);
  warpToEvenArea(std::vector<double>(points.size(), 0.0), points);
  EXPECT_EQ(points, before);
}

TEST(AreaWarp, SameBitsWhateverTheThreadCount) {
  const int threads = omp_get_max_threads();
  std::vector<double> area;
  std::vector<Eigen::Vector3d> one = crowded(0.7), two = one;
  for (std::size_t i = 0; i < one.size(); ++i) area.push_back(1.0 + double(i % 7));
  omp_set_num_threads(1);
  warpToEvenArea(area, one, coarse(0.3));
  omp_set_num_threads(2);
  warpToEvenArea(area, two, coarse(0.3));
  omp_set_num_threads(threads);
  EXPECT_EQ(one, two);
}

}  // namespace
}  // namespace surfelwave
