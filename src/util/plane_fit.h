// Internal: the least-squares plane of a few points (Hoppe et al. 1992), shared by the normal
// estimate of an input and the splat fit of a decoded set.
#pragma once

#include <Eigen/Eigenvalues>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace surfelwave {

// Writes the unit normal of the plane through points[index[0..count)]: the eigenvector of the
// smallest eigenvalue of their covariance. Returns false when they span no plane (a line or a
// single point), where the normal written is one perpendicular to the line.
inline bool fitPlaneNormal(const std::vector<Eigen::Vector3d>& points, const uint32_t* index, std::size_t count,
                           Eigen::Vector3d& normal) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (std::size_t a = 0; a < count; ++a) mean += points[index[a]];
  mean /= double(count);
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (std::size_t a = 0; a < count; ++a) {
    const Eigen::Vector3d d = points[index[a]] - mean;
    cov.noalias() += d * d.transpose();
  }
  // The iterative solver: the closed form (computeDirect, 12 % faster in the splat fit) picks
  // another perpendicular where the points lie on a line (quantised clouds have neighbourhoods of
  // two or three distinct points), which moved the E_RMS of Draco's decodes by up to 23 %.
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver;
  solver.compute(cov);
  normal = solver.eigenvectors().col(0).normalized();
  return solver.eigenvalues()(1) > 1e-12 * solver.eigenvalues()(2);
}

}  // namespace surfelwave
