// Internal: the least-squares plane of a few points (Hoppe et al. 1992), shared by the normal
// estimate of an input and the splat fit of a decoded set.
#pragma once

#include <Eigen/Eigenvalues>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace surfelwave {

// Writes the unit normal of the plane through points[index[0..count)]: the eigenvector of the
// smallest eigenvalue of their covariance (closed form). Returns false when they span no plane
// (a line or a single point), where the normal written is arbitrary.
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
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver;
  solver.computeDirect(cov);
  normal = solver.eigenvectors().col(0).normalized();
  const Eigen::Vector3d& eigenvalues = solver.eigenvalues();
  return eigenvalues(1) > 1e-12 * eigenvalues(2);
}

}  // namespace surfelwave
