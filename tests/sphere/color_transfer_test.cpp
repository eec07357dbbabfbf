#include "sphere/color_transfer.h"

#include <gtest/gtest.h>
#include <omp.h>

namespace surfelwave {
namespace {

TEST(ColorTransfer, TargetsTakeTheMeanOfTheSurfelsTheyAreNearestToElseTheirNearestSurfel) {
  // Surfels on a line at x = 0, 1, 2, 3 with colours; targets at 0.1, 0.4, 2.5 and 10 (far
  // beyond the last surfel).
  const std::vector<Eigen::Vector3d> positions = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {3, 0, 0}};
  const std::vector<Eigen::Vector3f> colors = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 1, 1}};
  const std::vector<Eigen::Vector3d> targets = {{0.1, 0, 0}, {0.4, 0, 0}, {2.5, 0, 0}, {10, 0, 0}};
  // Surfel 0 is nearest to target 0; 1 to target 1 (0.6 < 1.5); 2 and 3 to target 2 (3 is 0.5
  // from target 2 and 7 from target 3).
  const std::vector<Eigen::Vector3d> out = transferColors(positions, colors, targets);
  ASSERT_EQ(out.size(), 4u);
  EXPECT_EQ(out[0], Eigen::Vector3d(1, 0, 0));
  EXPECT_EQ(out[1], Eigen::Vector3d(0, 1, 0));
  EXPECT_EQ(out[2], Eigen::Vector3d(0.5, 0.5, 1.0));
  EXPECT_EQ(out[3], Eigen::Vector3d(1, 1, 1));  // claimed by nobody: its nearest surfel, 3
  // An inactive target is never claimed: surfel 0 goes to target 1 instead, which averages 0 and 1.
  const std::vector<Eigen::Vector3d> masked = transferColors(positions, colors, targets, {0, 1, 1, 1});
  EXPECT_EQ(masked[0], Eigen::Vector3d(1, 0, 0));  // its nearest surfel still
  EXPECT_EQ(masked[1], Eigen::Vector3d(0.5, 0.5, 0));
}

TEST(ColorTransfer, SameResultWithOneAndTwoThreads) {
  std::vector<Eigen::Vector3d> positions, targets;
  std::vector<Eigen::Vector3f> colors;
  for (int i = 0; i < 5000; ++i) {
    const double t = 0.37 * i;
    positions.push_back({std::cos(t), std::sin(t), 0.001 * i});
    colors.push_back({float(i % 7) / 7.0f, float(i % 11) / 11.0f, float(i % 3) / 3.0f});
  }
  for (int i = 0; i < 7000; ++i) targets.push_back({std::cos(0.29 * i), std::sin(0.29 * i), 0.0007 * i});
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  const std::vector<Eigen::Vector3d> one = transferColors(positions, colors, targets);
  omp_set_num_threads(2);
  const std::vector<Eigen::Vector3d> two = transferColors(positions, colors, targets);
  omp_set_num_threads(threads);
  EXPECT_EQ(one, two);
}

}  // namespace
}  // namespace surfelwave
