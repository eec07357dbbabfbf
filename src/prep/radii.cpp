// Surfel radii from neighbour spacing (distance to the k-th nearest other surfel, the rule
// of the extended spheres-of-influence graph), the median spacing, and the loading pipeline
// file → mesh → surfels → missing attributes estimated.
#include <algorithm>
#include <cmath>
#include <string>

#include "surfelwave/prep.h"
#include "util/knn.h"

namespace surfelwave {

Status estimateRadii(SurfelSet& surfels, const RadiusOptions& options) {
  if (options.neighbours < 1)
    return Status(ErrorCode::kInvalidArgument, "estimateRadii: neighbours must be at least 1");
  const std::size_t n = surfels.size();
  if (n < 2)
    return Status(ErrorCode::kInvalidArgument, "estimateRadii: needs at least 2 surfels, got " + std::to_string(n));
  const std::size_t k = std::min(static_cast<std::size_t>(options.neighbours) + 1, n);  // with the query point
  const PointKdTree tree(surfels.position);
  surfels.radius.resize(n);
  const auto m = static_cast<std::ptrdiff_t>(n);
#pragma omp parallel
  {
    std::vector<uint32_t> index(k);
    std::vector<double> dist2(k);
#pragma omp for schedule(static)
    for (std::ptrdiff_t i = 0; i < m; ++i) {
      const std::size_t found = tree.knn(surfels.position[i], k, index.data(), dist2.data());
      surfels.radius[i] = std::sqrt(dist2[found - 1]);
    }
  }
  return Status();
}

double medianSpacing(const SurfelSet& surfels) {
  const std::size_t n = surfels.size();
  if (n < 2) return 0.0;
  const PointKdTree tree(surfels.position);
  std::vector<double> spacing(n);
  const auto m = static_cast<std::ptrdiff_t>(n);
#pragma omp parallel for schedule(static)
  for (std::ptrdiff_t i = 0; i < m; ++i) {
    uint32_t index[2];
    double dist2[2];
    tree.knn(surfels.position[i], 2, index, dist2);
    spacing[i] = std::sqrt(dist2[1]);
  }
  const auto middle = spacing.begin() + static_cast<std::ptrdiff_t>(n / 2);
  std::nth_element(spacing.begin(), middle, spacing.end());
  if (n % 2 == 1) return *middle;
  const double below = *std::max_element(spacing.begin(), middle);
  return 0.5 * (below + *middle);
}

Status completeAttributes(SurfelSet& surfels, ReadReport* report) {
  if (!surfels.consistent())
    return Status(ErrorCode::kInvalidArgument,
                  "completeAttributes: attribute arrays do not all have one entry per surfel");
  if (surfels.empty()) return Status();
  if (!surfels.hasNormals()) {
    if (Status s = estimateNormals(surfels); !s.ok()) return s;
    if (report) report->estimated.push_back("normal");
  }
  if (!surfels.hasRadii()) {
    if (Status s = estimateRadii(surfels); !s.ok()) return s;
    if (report) report->estimated.push_back("radius");
  }
  return Status();
}

Result<SurfelSet> loadSurfels(const std::string& path, ReadReport* report, MeshTopology* topology) {
  Result<Mesh> mesh = readMesh(path, report);
  if (!mesh.ok()) return mesh.status();
  if (topology) *topology = mesh->hasFaces() ? meshTopology(*mesh) : MeshTopology{};
  Result<SurfelSet> surfels = meshToSurfels(*mesh, report);
  if (!surfels.ok()) return Status(surfels.status().code(), path + ": " + surfels.status().message());
  if (Status s = completeAttributes(*surfels, report); !s.ok()) return Status(s.code(), path + ": " + s.message());
  return surfels;
}

}  // namespace surfelwave
