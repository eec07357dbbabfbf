// Quality of a spherical map: the mapping error of Darom et al. 2006, eq. 3 (normalised as the
// root of the mean, ALGORITHMS.md §4.3a), and the fraction of surfels whose neighbourhood is
// mirrored on the sphere (beyond the paper).
#include <algorithm>
#include <cmath>
#include <numeric>

#include "surfelwave/mapping.h"
#include "util/random.h"
#include "util/sphere_math.h"

namespace surfelwave {
MappingError mappingError(const SurfelGraph& graph, const SpherePoints& sphere, double scale, std::size_t samples,
                          uint64_t seed) {
  const std::size_t n = graph.vertexCount();
  MappingError error;
  if (n < 2 || sphere.size() != n || !(scale > 0.0)) return error;
  // Distinct sample surfels drawn with a fixed seed.
  std::vector<uint32_t> chosen;
  if (samples >= n) {
    chosen.resize(n);
    std::iota(chosen.begin(), chosen.end(), 0u);
  } else {
    std::vector<uint8_t> taken(n, 0);
    const uint64_t stream = mix64(seed ^ 0x4d617070696e67ull);
    for (uint64_t k = 0; chosen.size() < samples; ++k) {
      const auto j = static_cast<uint32_t>(uniformAt(stream, k) * static_cast<double>(n));
      if (!taken[j]) {
        taken[j] = 1;
        chosen.push_back(j);
      }
    }
  }
  const std::vector<float> rows = distanceRows(graph, chosen);
  error.per_surfel.assign(n, 0.0);
#pragma omp parallel for schedule(static)
  for (std::size_t i = 0; i < n; ++i) {
    double sum = 0.0;
    std::size_t terms = 0;
    for (std::size_t s = 0; s < chosen.size(); ++s) {
      const double delta = rows[s * n + i] / scale;
      if (chosen[s] == i || !(delta > 0.0)) continue;
      const double e = (arcLength(sphere[i], sphere[chosen[s]]) - delta) / delta;
      sum += e * e;
      ++terms;
    }
    error.per_surfel[i] = terms ? std::sqrt(sum / static_cast<double>(terms)) : 0.0;
  }
  // Summed in order, not by an OpenMP reduction, so that the figure does not depend on the thread count.
  double total = 0.0;
  for (double e : error.per_surfel) total += e * e;
  error.rms = std::sqrt(total / static_cast<double>(n));
  return error;
}

double foldedFraction(const SurfelSet& surfels, const SurfelGraph& graph, const SpherePoints& sphere,
                      std::vector<uint8_t>* folded) {
  const std::size_t n = graph.vertexCount();
  if (n == 0 || !surfels.hasNormals() || sphere.size() != n || surfels.size() != n) return 0.0;
  // +1: orientation kept, −1: mirrored, 0: undetermined (too few or collinear neighbours).
  std::vector<int8_t> sign(n, 0);
#pragma omp parallel for schedule(dynamic, 1024)
  for (std::size_t i = 0; i < n; ++i) {
    Eigen::Vector3d e1, e2, f1, f2;
    tangentBasis(surfels.normal[i], e1, e2);
    tangentBasis(sphere[i], f1, f2);
    // det of Σ b aᵀ has the sign of det M for the least-squares map M a ≈ b (Σ a aᵀ is PSD).
    Eigen::Matrix2d ba = Eigen::Matrix2d::Zero();
    for (uint32_t j : graph.neighbours(static_cast<uint32_t>(i))) {
      const Eigen::Vector3d dp = surfels.position[j] - surfels.position[i];
      const Eigen::Vector3d dy = sphere[j] - sphere[i];
      const Eigen::Vector2d a(dp.dot(e1), dp.dot(e2)), b(dy.dot(f1), dy.dot(f2));
      ba += b * a.transpose();
    }
    const double det = ba.determinant();
    const double scale = ba.squaredNorm();
    if (scale > 0.0 && std::abs(det) > 1e-12 * scale) sign[i] = det > 0.0 ? 1 : -1;
  }
  // A map mirrored as a whole is still one-to-one: folds are the surfels against the majority.
  const auto positive = std::count(sign.begin(), sign.end(), int8_t{1});
  const auto negative = std::count(sign.begin(), sign.end(), int8_t{-1});
  const int8_t minority = positive >= negative ? -1 : 1;
  if (folded) {
    folded->assign(n, 0);
    for (std::size_t i = 0; i < n; ++i) (*folded)[i] = sign[i] == minority;
  }
  return static_cast<double>(std::min(positive, negative)) / static_cast<double>(n);
}

}  // namespace surfelwave
