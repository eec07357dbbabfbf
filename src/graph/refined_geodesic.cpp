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
  double ab = 0.0, xv = 0.0, yv = 0.0, half_inv_ab = 0.0;
};

UnfoldedTriangle unfold(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& v) {
  UnfoldedTriangle t;
  const double ab2 = (b - a).squaredNorm();
  if (ab2 <= 0.0) return t;
  const double ab = std::sqrt(ab2);
  const double av2 = (v - a).squaredNorm(), bv2 = (v - b).squaredNorm();
  const double xv = (av2 - bv2 + ab2) / (2.0 * ab);
  const double yv2 = av2 - xv * xv;
  t.ab = ab;
  t.half_inv_ab = 0.5 / ab;
  t.xv = xv;
  t.yv = yv2 > 1e-12 * ab2 ? std::sqrt(yv2) : 0.0;
  return t;
}

// Distance at v from a point source at distances da, db from a, b; +inf when the circles do not
// meet or the source's ray to v does not cross the edge ab. The source s = (xs, ys), ys < 0; the
// ray crosses y = 0 at xs + (xv − xs)·(−ys)/(yv − ys), tested without the division.
double pointSourceUpdate(const UnfoldedTriangle& t, double da, double db) {
  if (t.yv <= 0.0) return std::numeric_limits<double>::infinity();
  const double ab = t.ab;
  const double xs = (da * da - db * db + ab * ab) * t.half_inv_ab;
  const double ys2 = da * da - xs * xs;
  if (ys2 < 0.0) return std::numeric_limits<double>::infinity();
  const double ys = -std::sqrt(ys2);
  const double dx = t.xv - xs, dy = t.yv - ys;  // dy > 0
  const double crossing = xs * dy - dx * ys;    // (crossing abscissa) · dy
  if (crossing < 0.0 || crossing > ab * dy) return std::numeric_limits<double>::infinity();
  return std::sqrt(dx * dx + dy * dy);
}

}  // namespace

struct RefinedGeodesicSolver::Impl {
  const SurfelSet* surfels;
  const SurfelGraph* graph;
  // Fan of v: fan[fan_offsets[v] .. fan_offsets[v+1]) sorted by angle about n_v; triangle[k]
  // is (fan[k], next entry cyclically, v) unfolded, with ab = 0 where the two do not span one.
  std::vector<uint32_t> fan_offsets, fan;
  std::vector<UnfoldedTriangle> triangle;
  // For CSR edge e = (u → w) with u in w's fan: the fan triangles of w on either side of u,
  // (u, next, w) and (prev, u, w), by their third corner and their index in `triangle`; stored
  // along the edges so that relaxing an edge reads them in order.
  static constexpr uint32_t kNotInFan = 0xFFFFFFFF;
  struct EdgeFan {
    uint32_t next = kNotInFan, prev = kNotInFan;  // third corners
    uint32_t next_triangle = 0, prev_triangle = 0;
  };
  std::vector<EdgeFan> edge_fan;
  std::vector<double> dist;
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
    edge_fan.assign(graph->targets.size(), EdgeFan{});
#pragma omp parallel for schedule(dynamic, 1024)
    for (std::size_t u = 0; u < graph->vertexCount(); ++u)
      for (uint32_t e = graph->offsets[u]; e < graph->offsets[u + 1]; ++e) {
        const uint32_t w = graph->targets[e];
        const uint32_t begin = fan_offsets[w], m = fan_offsets[w + 1] - begin;
        for (uint32_t k = 0; k < m; ++k)
          if (fan[begin + k] == u) {
            const uint32_t next = begin + (k + 1 == m ? 0 : k + 1), prev = begin + (k == 0 ? m - 1 : k - 1);
            edge_fan[e] = {fan[next], fan[prev], begin + k, prev};
          }
      }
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
}
RefinedGeodesicSolver::~RefinedGeodesicSolver() = default;
RefinedGeodesicSolver::RefinedGeodesicSolver(RefinedGeodesicSolver&&) noexcept = default;
RefinedGeodesicSolver& RefinedGeodesicSolver::operator=(RefinedGeodesicSolver&&) noexcept = default;

std::span<const double> RefinedGeodesicSolver::run(uint32_t source) {
  Impl& s = *impl_;
  const SurfelGraph& g = *s.graph;
  std::fill(s.dist.begin(), s.dist.end(), std::numeric_limits<double>::infinity());
  s.dist[source] = 0.0;
  // A triangle update can beat both of its corners and so fall below the key being scanned;
  // it is clamped to that key, which keeps the keys monotone for the radix heap (the clamp
  // only ever raises a distance, and only where the update would have been non-causal).
  // A corner of a fan triangle is final exactly when its distance is at most the key being
  // scanned (keys are monotone and no update goes below that key).
  const uint32_t* offsets = g.offsets.data();
  const uint32_t* targets = g.targets.data();
  const double* weights = g.weights.data();
  const Impl::EdgeFan* edge_fan = s.edge_fan.data();
  const UnfoldedTriangle* triangle = s.triangle.data();
  double* dist = s.dist.data();
  RadixHeapQueue& queue = s.queue;
  queue.clear();
  queue.push(0.0, source);
  while (!queue.empty()) {
    const auto [d, u] = queue.pop();
    if (d != dist[u]) continue;
    const uint32_t end = offsets[u + 1];
    for (uint32_t e = offsets[u]; e < end; ++e) {
      const uint32_t w = targets[e];
      const double dist_w = dist[w];
      if (dist_w <= d) continue;  // final already (or ties d): every candidate is ≥ d
      double candidate = d + weights[e];
      if (const Impl::EdgeFan& f = edge_fan[e]; f.next != Impl::kNotInFan) {
        const double d_next = dist[f.next], d_prev = dist[f.prev];
        if (d_next <= d) candidate = std::min(candidate, pointSourceUpdate(triangle[f.next_triangle], d, d_next));
        if (d_prev <= d) candidate = std::min(candidate, pointSourceUpdate(triangle[f.prev_triangle], d_prev, d));
        candidate = std::max(d, candidate);
      }
      if (candidate < dist_w) {
        dist[w] = candidate;
        queue.push(candidate, w);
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
