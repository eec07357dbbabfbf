#include "sphere/color_transfer.h"

#include <cstddef>

#include "util/knn.h"

namespace surfelwave {

std::vector<Eigen::Vector3d> transferColors(const std::vector<Eigen::Vector3d>& positions,
                                            const std::vector<Eigen::Vector3f>& colors,
                                            const std::vector<Eigen::Vector3d>& targets,
                                            const std::vector<uint8_t>& active) {
  const std::size_t m = targets.size();
  std::vector<Eigen::Vector3d> out(m, Eigen::Vector3d::Zero());
  if (m == 0 || positions.empty()) return out;
  std::vector<uint32_t> slot_of;  // active targets, in order
  std::vector<Eigen::Vector3d> active_targets;
  if (!active.empty()) {
    for (std::size_t t = 0; t < m; ++t)
      if (active[t]) {
        slot_of.push_back(uint32_t(t));
        active_targets.push_back(targets[t]);
      }
  }
  const std::vector<Eigen::Vector3d>& claimable = active.empty() ? targets : active_targets;
  std::vector<uint32_t> claimed(positions.size(), UINT32_MAX);
  if (!claimable.empty()) {
    const PointKdTree target_tree(claimable);
#pragma omp parallel for schedule(static)
    for (std::size_t i = 0; i < positions.size(); ++i) {
      uint32_t nearest = 0;
      double d2 = 0.0;
      target_tree.knn(positions[i], 1, &nearest, &d2);
      claimed[i] = active.empty() ? nearest : slot_of[nearest];
    }
  }
  std::vector<uint32_t> count(m, 0);
  for (std::size_t i = 0; i < positions.size(); ++i) {  // in surfel order: the sums do not depend on threads
    if (claimed[i] == UINT32_MAX) continue;
    out[claimed[i]] += colors[i].cast<double>();
    ++count[claimed[i]];
  }
  const PointKdTree surfel_tree(positions);
#pragma omp parallel for schedule(static)
  for (std::size_t t = 0; t < m; ++t) {
    if (count[t] > 0) {
      out[t] /= double(count[t]);
      continue;
    }
    uint32_t nearest = 0;
    double d2 = 0.0;
    surfel_tree.knn(targets[t], 1, &nearest, &d2);
    out[t] = colors[nearest].cast<double>();
  }
  return out;
}

}  // namespace surfelwave
