// Splats of surfels made from the vertices of a mesh whose triangles may span gaps (the decoded
// grid where the spherical map crushed a part: an ear, a limb). The mesh gives such a vertex a
// normal across the gap and a radius the size of the gap, and the splats stand edge-on or hang
// over the surface. Here each surfel's normal is the PCA normal of its nearest surfels in space
// (Hoppe et al. 1992), turned to the side of the mesh normal, and its radius the smaller of the
// mesh's and the distance to its k-th nearest other surfel (the rule of estimateRadii).
#include <algorithm>
#include <cmath>
#include <string>

#include "surfelwave/prep.h"
#include "util/knn.h"
#include "util/morton.h"
#include "util/plane_fit.h"

namespace surfelwave {

Status fitSplatsToNeighbours(SurfelSet& surfels, const SplatFitOptions& options) {
  if (options.normal_neighbours < 3 || options.radius_neighbour < 1)
    return Status(ErrorCode::kInvalidArgument,
                  "fitSplatsToNeighbours: needs at least 3 normal neighbours and a radius neighbour of at least 1");
  const std::size_t n = surfels.size();
  if (n < 3) return Status();  // too few for a plane: the mesh's splats stand
  if (!surfels.hasNormals() || !surfels.hasRadii())
    return Status(ErrorCode::kInvalidArgument, "fitSplatsToNeighbours: the surfels need normals and radii to refine");
  for (const Eigen::Vector3d& q : surfels.position)
    if (!q.allFinite()) return Status(ErrorCode::kInvalidArgument, "fitSplatsToNeighbours: a position is not finite");
  const std::size_t k = std::min(std::size_t(std::max(options.normal_neighbours, options.radius_neighbour + 1)), n);
  const std::size_t normal_k = std::min(std::size_t(options.normal_neighbours), k);
  const std::size_t radius_k = std::min(std::size_t(options.radius_neighbour), k - 1);  // the query point comes first
  // The points in Morton order, searched in that order: a decoded grid lists its vertices coarse
  // level first, so that in its own order neither the tree's leaves nor the queries are near in memory.
  const std::vector<uint32_t> order = mortonOrder(surfels.position);
  std::vector<Eigen::Vector3d> p(n);
  for (std::size_t q = 0; q < n; ++q) p[q] = surfels.position[order[q]];
  const PointKdTree tree(p);
  const auto m = static_cast<std::ptrdiff_t>(n);
#pragma omp parallel
  {
    std::vector<uint32_t> index(k);
    std::vector<double> dist2(k);
#pragma omp for schedule(static)
    for (std::ptrdiff_t q = 0; q < m; ++q) {
      const std::size_t i = order[std::size_t(q)];
      const std::size_t found = tree.knn(p[std::size_t(q)], k, index.data(), dist2.data());
      // A line or a point of neighbours has no plane: the mesh normal stands.
      Eigen::Vector3d fitted;
      if (fitPlaneNormal(p, index.data(), std::min(normal_k, found), fitted)) {
        Eigen::Vector3d& normal = surfels.normal[i];
        normal = fitted.dot(normal) < 0.0 ? Eigen::Vector3d(-fitted) : fitted;
      }
      const std::size_t r = std::min(radius_k, found - 1);
      if (r > 0) {
        double& radius = surfels.radius[i];
        radius = std::min(radius, std::sqrt(dist2[r]));
      }
    }
  }
  return Status();
}

}  // namespace surfelwave
