// Refined geodesics on surfel sets, beyond Darom et al. 2006 (whose §7 names better geodesics as
// future work). Distances: Dijkstra on the surfel graph where a vertex may also be reached
// through a triangle of its tangent-plane fan by the point-source update of fast marching
// (in the spirit of Kimmel & Sethian 1998 and of the "virtual source" updates of exact mesh
// geodesics): unfold (a, b, v) into the plane, put the source where the circles of radii d_a, d_b
// about a and b meet on the far side of ab, and take |s − v| when the segment s→v crosses ab.
// Paths: the graph path straightened on the surface (moved to the chord of its neighbours and
// projected onto a weighted tangent plane of the nearest surfels) until its length settles.
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "graph/shortest_path_queues.h"
#include "surfelwave/geodesic.h"
#include "util/knn.h"
#include "util/sphere_math.h"

namespace surfelwave {
namespace {

// Triangle (a, b, v) unfolded into the plane: a at the origin, b at (ab, 0), v at (xv, yv), yv > 0.
struct UnfoldedTriangle {
  double ab = 0.0, xv = 0.0, yv = 0.0;
};

UnfoldedTriangle unfold(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& v) {
  UnfoldedTriangle t;
  const double ab2 = (b - a).squaredNorm();
  if (ab2 <= 0.0) return t;
  t.ab = std::sqrt(ab2);
  const double av2 = (v - a).squaredNorm(), bv2 = (v - b).squaredNorm();
  t.xv = (av2 - bv2 + ab2) / (2.0 * t.ab);
  const double yv2 = av2 - t.xv * t.xv;
  t.yv = yv2 > 1e-12 * ab2 ? std::sqrt(yv2) : 0.0;
  return t;
}

// Distance at v from a point source at distances da, db from a, b; +inf when the circles do not
// meet or the source's ray to v does not cross the edge ab.
double pointSourceUpdate(const UnfoldedTriangle& t, double da, double db) {
  if (t.yv <= 0.0) return std::numeric_limits<double>::infinity();
  const double xs = (da * da - db * db + t.ab * t.ab) / (2.0 * t.ab);
  const double ys2 = da * da - xs * xs;
  if (ys2 < 0.0) return std::numeric_limits<double>::infinity();
  const double ys = -std::sqrt(ys2);
  const double xc = xs + (t.xv - xs) * (-ys) / (t.yv - ys);
  if (xc < 0.0 || xc > t.ab) return std::numeric_limits<double>::infinity();
  return std::hypot(t.xv - xs, t.yv - ys);
}


}  // namespace

struct RefinedGeodesicSolver::Impl {
  const SurfelSet* surfels;
  const SurfelGraph* graph;
  // Fan of v: fan[fan_offsets[v] .. fan_offsets[v+1]) sorted by angle about n_v; triangle[k]
  // is (fan[k], next entry cyclically, v) unfolded, with ab = 0 where the two do not span one.
  std::vector<uint32_t> fan_offsets, fan;
  std::vector<UnfoldedTriangle> triangle;
  // For CSR edge k = (u → w): the position of u in w's fan, or kNotInFan.
  static constexpr uint8_t kNotInFan = 0xFF;
  std::vector<uint8_t> fan_slot;
  std::vector<double> dist;
  std::vector<uint8_t> done;
  RadixHeapQueue queue;

  void buildFans(int fan_size) {
    const std::size_t n = graph->vertexCount();
    fan_offsets.assign(n + 1, 0);
    for (std::size_t v = 0; v < n; ++v)
      fan_offsets[v + 1] = fan_offsets[v] + std::min<uint32_t>(fan_size, graph->offsets[v + 1] - graph->offsets[v]);
    fan.resize(fan_offsets[n]);
    triangle.assign(fan_offsets[n], UnfoldedTriangle{});
#pragma omp parallel
    {
      std::vector<std::pair<double, uint32_t>> by_length, by_angle;
#pragma omp for schedule(dynamic, 1024)
      for (std::size_t v = 0; v < n; ++v) {
        by_length.clear();
        for (uint32_t k = graph->offsets[v]; k < graph->offsets[v + 1]; ++k)
          by_length.emplace_back(graph->weights[k], graph->targets[k]);
        const std::size_t m = fan_offsets[v + 1] - fan_offsets[v];
        std::partial_sort(by_length.begin(), by_length.begin() + m, by_length.end());
        Eigen::Vector3d e1, e2;
        tangentBasis(surfels->normal[v], e1, e2);
        by_angle.clear();
        for (std::size_t k = 0; k < m; ++k) {
          const Eigen::Vector3d d = surfels->position[by_length[k].second] - surfels->position[v];
          by_angle.emplace_back(std::atan2(d.dot(e2), d.dot(e1)), by_length[k].second);
        }
        std::sort(by_angle.begin(), by_angle.end());
        for (std::size_t k = 0; k < m; ++k) {
          const uint32_t a = by_angle[k].second, b = by_angle[(k + 1) % m].second;
          fan[fan_offsets[v] + k] = a;
          const double gap = (k + 1 < m ? by_angle[k + 1].first : by_angle[0].first + 2.0 * std::numbers::pi) - by_angle[k].first;
          if (m >= 3 && gap < 0.75 * std::numbers::pi)
            triangle[fan_offsets[v] + k] = unfold(surfels->position[a], surfels->position[b], surfels->position[v]);
        }
      }
    }
  }

  void buildSlots() {
    fan_slot.assign(graph->targets.size(), kNotInFan);
#pragma omp parallel for schedule(dynamic, 1024)
    for (std::size_t u = 0; u < graph->vertexCount(); ++u)
      for (uint32_t e = graph->offsets[u]; e < graph->offsets[u + 1]; ++e) {
        const uint32_t w = graph->targets[e];
        for (uint32_t k = fan_offsets[w]; k < fan_offsets[w + 1]; ++k)
          if (fan[k] == u) fan_slot[e] = static_cast<uint8_t>(k - fan_offsets[w]);
      }
  }

  // Best point-source update at v through the fan triangles on either side of u (slot k).
  double throughFan(uint32_t v, uint32_t u, uint32_t k) const {
    const uint32_t begin = fan_offsets[v], m = fan_offsets[v + 1] - begin;
    const uint32_t next = begin + (k + 1 == m ? 0 : k + 1), prev = begin + (k == 0 ? m - 1 : k - 1);
    double best = std::numeric_limits<double>::infinity();
    if (done[fan[next]]) best = std::min(best, pointSourceUpdate(triangle[begin + k], dist[u], dist[fan[next]]));
    if (done[fan[prev]]) best = std::min(best, pointSourceUpdate(triangle[prev], dist[fan[prev]], dist[u]));
    return best;
  }
};

RefinedGeodesicSolver::RefinedGeodesicSolver(const SurfelSet& surfels, const SurfelGraph& graph,
                                             const RefinedGeodesicOptions& options)
    : impl_(std::make_unique<Impl>()) {
  assert(surfels.hasNormals() && surfels.size() == graph.vertexCount());
  impl_->surfels = &surfels;
  impl_->graph = &graph;
  impl_->buildFans(std::clamp(options.fan_size, 3, 64));
  impl_->buildSlots();
  impl_->dist.assign(graph.vertexCount(), std::numeric_limits<double>::infinity());
  impl_->done.assign(graph.vertexCount(), 0);
}
RefinedGeodesicSolver::~RefinedGeodesicSolver() = default;
RefinedGeodesicSolver::RefinedGeodesicSolver(RefinedGeodesicSolver&&) noexcept = default;
RefinedGeodesicSolver& RefinedGeodesicSolver::operator=(RefinedGeodesicSolver&&) noexcept = default;

std::span<const double> RefinedGeodesicSolver::run(uint32_t source) {
  Impl& s = *impl_;
  const SurfelGraph& g = *s.graph;
  std::fill(s.dist.begin(), s.dist.end(), std::numeric_limits<double>::infinity());
  std::fill(s.done.begin(), s.done.end(), 0);
  s.dist[source] = 0.0;
  // A triangle update can beat both of its corners and so fall below the key being scanned;
  // it is clamped to that key, which keeps the keys monotone for the radix heap (the clamp
  // only ever raises a distance, and only where the update would have been non-causal).
  s.queue.clear();
  s.queue.push(0.0, source);
  while (!s.queue.empty()) {
    const auto [d, u] = s.queue.pop();
    if (s.done[u] || d != s.dist[u]) continue;
    s.done[u] = 1;
    for (uint32_t e = g.offsets[u]; e < g.offsets[u + 1]; ++e) {
      const uint32_t w = g.targets[e];
      if (s.done[w]) continue;
      double candidate = d + g.weights[e];
      if (s.fan_slot[e] != Impl::kNotInFan) candidate = std::max(d, std::min(candidate, s.throughFan(w, u, s.fan_slot[e])));
      if (candidate < s.dist[w]) {
        s.dist[w] = candidate;
        s.queue.push(candidate, w);
      }
    }
  }
  return s.dist;
}

std::span<const double> RefinedGeodesicSolver::distances() const { return impl_->dist; }

Result<SurfacePath> shortestPath(const SurfelSet& surfels, const SurfelGraph& graph, uint32_t source, uint32_t target,
                                 bool refine) {
  const std::size_t n = graph.vertexCount();
  if (source >= n || target >= n)
    return Status(ErrorCode::kInvalidArgument, "shortest path: surfel index out of range (surfels: " + std::to_string(n) + ")");
  DijkstraSolver solver(graph, QueueKind::kBinaryHeap);
  solver.run(source);
  const std::vector<uint32_t> vertices = solver.pathTo(target);
  if (vertices.empty()) return Status(ErrorCode::kDisconnected, "shortest path: the target is not reachable from the source");
  SurfacePath path;
  for (uint32_t v : vertices) path.points.push_back(surfels.position[v]);
  auto length = [](const std::vector<Eigen::Vector3d>& pts) {
    double l = 0.0;
    for (std::size_t i = 1; i < pts.size(); ++i) l += (pts[i] - pts[i - 1]).norm();
    return l;
  };
  if (refine && path.points.size() > 2 && surfels.hasNormals()) {
    const PointKdTree tree(surfels.position);
    const bool radii = surfels.hasRadii();
    constexpr std::size_t kNeighbours = 8;
    uint32_t idx[kNeighbours];
    double d2[kNeighbours];
    // Weighted tangent plane of the nearest surfels (one MLS-like projection step, twice).
    auto project = [&](Eigen::Vector3d x) {
      for (int step = 0; step < 2; ++step) {
        const std::size_t found = tree.knn(x, kNeighbours, idx, d2);
        const double h2 = radii ? std::pow(surfels.radius[idx[0]], 2) : std::max(d2[found - 1], 1e-300);
        Eigen::Vector3d c = Eigen::Vector3d::Zero(), nrm = Eigen::Vector3d::Zero();
        double wsum = 0.0;
        for (std::size_t k = 0; k < found; ++k) {
          const double w = std::exp(-d2[k] / h2);
          c += w * surfels.position[idx[k]];
          nrm += w * surfels.normal[idx[k]];
          wsum += w;
        }
        if (wsum <= 0.0 || nrm.norm() == 0.0) break;
        c /= wsum;
        nrm.normalize();
        x -= (x - c).dot(nrm) * nrm;
      }
      return x;
    };
    double previous = length(path.points);
    for (int iteration = 0; iteration < 500; ++iteration) {
      for (std::size_t i = 1; i + 1 < path.points.size(); ++i)
        path.points[i] = project(0.5 * (path.points[i - 1] + path.points[i + 1]));
      const double now = length(path.points);
      if (previous - now <= 1e-10 * previous) break;
      previous = now;
    }
  }
  path.length = length(path.points);
  return path;
}

}  // namespace surfelwave
