#include "sphere/cell_fit.h"

#include <cmath>
#include <cstdint>

#include "util/knn.h"

namespace surfelwave {
namespace {

// The mean of a cell's unit normals has length 1 when they all agree, about cos θ when they
// spread by θ, near 0 when the cell holds both sides of a thin sheet: below this, no one plane
// stands for the cell.
constexpr double kLeastMeanNormal = 0.5;

}  // namespace

void fitVerticesToCells(const std::vector<Eigen::Vector3d>& position, const std::vector<Eigen::Vector3d>& normal,
                        std::vector<Eigen::Vector3d>& vertex, CellFitReport* report) {
  CellFitReport local;
  CellFitReport& r = report ? *report : local;
  r = CellFitReport{};
  const std::size_t n = position.size(), nv = vertex.size();
  if (n == 0 || nv == 0 || normal.size() != n) return;
  std::vector<uint32_t> cell(n);
  {
    const PointKdTree tree(vertex);
#pragma omp parallel for schedule(static)
    for (std::size_t i = 0; i < n; ++i) {
      uint32_t nearest = 0;
      double distance2 = 0.0;
      tree.knn(position[i], 1, &nearest, &distance2);
      cell[i] = nearest;
    }
  }
  // In surfel order, so the sums do not depend on the threads.
  std::vector<Eigen::Vector3d> normal_sum(nv, Eigen::Vector3d::Zero());
  std::vector<uint32_t> count(nv, 0);
  for (std::size_t i = 0; i < n; ++i) {
    normal_sum[cell[i]] += normal[i];
    ++count[cell[i]];
  }
  std::vector<Eigen::Vector3d> direction(nv, Eigen::Vector3d::Zero());  // zero: the vertex stays
  for (std::size_t v = 0; v < nv; ++v) {
    const double length = normal_sum[v].norm();
    if (count[v] > 0 && length >= kLeastMeanNormal * double(count[v])) direction[v] = normal_sum[v] / length;
  }
  std::vector<double> offset_sum(nv, 0.0);
  for (std::size_t i = 0; i < n; ++i) {
    const uint32_t v = cell[i];
    offset_sum[v] += (position[i] - vertex[v]).dot(direction[v]);
  }
  double shift2 = 0.0;
  for (std::size_t v = 0; v < nv; ++v) {
    if (direction[v].isZero()) continue;
    const double shift = offset_sum[v] / double(count[v]);
    vertex[v] += shift * direction[v];
    shift2 += shift * shift;
    ++r.moved;
  }
  if (r.moved > 0) r.rms_shift = std::sqrt(shift2 / double(r.moved));
}

}  // namespace surfelwave
