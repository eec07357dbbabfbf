// Internal: small helpers for points on the unit sphere (ALGORITHMS.md §0.2, §0.4, §4.2): arc
// lengths by atan2 (accurate near 0 and π), tangent bases, projection onto the tangent plane, the
// normalising retraction, and well-spread test directions.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

namespace surfelwave {

// Arc length between two unit vectors, in [0, π]: atan2(|a × b|, a · b).
inline double arcLength(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

// An orthonormal basis (e1, e2) of the tangent plane at the unit vector x, with e1 × e2 = x.
// A fixed function of x (no randomness), continuous away from the switch of helper axis.
inline void tangentBasis(const Eigen::Vector3d& x, Eigen::Vector3d& e1, Eigen::Vector3d& e2) {
  const Eigen::Vector3d helper = std::abs(x.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  e1 = (helper - helper.dot(x) * x).normalized();
  e2 = x.cross(e1);
}

// The component of v tangent to the sphere at the unit vector x.
inline Eigen::Vector3d projectToTangent(const Eigen::Vector3d& x, const Eigen::Vector3d& v) {
  return v - v.dot(x) * x;
}

// The normalising retraction R_x(v) = (x + v) / |x + v| (x itself when x + v vanishes).
inline Eigen::Vector3d retract(const Eigen::Vector3d& x, const Eigen::Vector3d& v) {
  const Eigen::Vector3d y = x + v;
  const double norm = y.norm();
  return norm > 0.0 ? Eigen::Vector3d(y / norm) : x;
}

// `count` nearly evenly spread unit vectors (the Fibonacci / golden-angle spiral).
inline std::vector<Eigen::Vector3d> fibonacciSphere(std::size_t count) {
  std::vector<Eigen::Vector3d> directions(count);
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  for (std::size_t k = 0; k < count; ++k) {
    const double z = 1.0 - (2.0 * static_cast<double>(k) + 1.0) / static_cast<double>(count);
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    const double phi = golden * static_cast<double>(k);
    directions[k] = Eigen::Vector3d(r * std::cos(phi), r * std::sin(phi), z);
  }
  return directions;
}

}  // namespace surfelwave
