// Internal: Morton (Z-order) ordering of 3-D points, so that arrays walked in space are also
// walked in memory.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cstdint>
#include <utility>
#include <vector>

#include "surfelwave/surfel_set.h"

namespace surfelwave {

// Spreads the low 21 bits of v to every third bit.
inline uint64_t spreadBits21(uint64_t v) {
  v &= 0x1fffff;
  v = (v | v << 32) & 0x1f00000000ffffull;
  v = (v | v << 16) & 0x1f0000ff0000ffull;
  v = (v | v << 8) & 0x100f00f00f00f00full;
  v = (v | v << 4) & 0x10c30c30c30c30c3ull;
  v = (v | v << 2) & 0x1249249249249249ull;
  return v;
}

// Indices of `points` sorted by their 63-bit Morton code over the bounding box (ties by index).
inline std::vector<uint32_t> mortonOrder(const std::vector<Eigen::Vector3d>& points) {
  const std::size_t n = points.size();
  const BoundingBox box = boundingBox(points);
  const Eigen::Vector3d extent = (box.max - box.min).cwiseMax(Eigen::Vector3d::Constant(1e-300));
  std::vector<std::pair<uint64_t, uint32_t>> keyed(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d u = ((points[i] - box.min).cwiseQuotient(extent) * 2097151.0).cwiseMax(0.0);
    keyed[i] = {spreadBits21(static_cast<uint64_t>(u.x())) | spreadBits21(static_cast<uint64_t>(u.y())) << 1 |
                    spreadBits21(static_cast<uint64_t>(u.z())) << 2,
                static_cast<uint32_t>(i)};
  }
  std::sort(keyed.begin(), keyed.end());
  std::vector<uint32_t> order(n);
  for (std::size_t k = 0; k < n; ++k) order[k] = keyed[k].second;
  return order;
}

}  // namespace surfelwave
