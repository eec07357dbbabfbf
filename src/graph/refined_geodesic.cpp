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
#include <type_traits>

#include "graph/shortest_path_queues.h"
#include "surfelwave/geodesic.h"
#include "util/knn.h"
#include "util/morton.h"
#include "util/sphere_math.h"

namespace surfelwave {
namespace {

// Triangle (a, b, v) unfolded into the plane: a at the origin, b at (ab, 0), v at (xv, yv), yv > 0.
struct UnfoldedTriangle {
  double ab = 0.0, xv = 0.0, yv = 0.0;
};
// As the solver reads it: 1 / (2 ab) and ab² (0 and 0 where the triangle is degenerate), in
// float, which keeps a run's memory traffic low; the rounding moves an update by about 1e-7 of
// its value.
struct UpdateTriangle {
  float inv_2ab = 0.0f, ab2 = 0.0f, xv = 0.0f, yv = 0.0f;
};
UpdateTriangle forUpdates(const UnfoldedTriangle& t) {
  if (!(t.yv > 0.0) || !(t.ab > 0.0)) return {};
  return {float(0.5 / t.ab), float(t.ab * t.ab), float(t.xv), float(t.yv)};
}

UnfoldedTriangle unfold(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& v) {
  UnfoldedTriangle t;
  const double ab2 = (b - a).squaredNorm();
  if (ab2 <= 0.0) return t;
  const double ab = std::sqrt(ab2);
  const double av2 = (v - a).squaredNorm(), bv2 = (v - b).squaredNorm();
  const double xv = (av2 - bv2 + ab2) / (2.0 * ab);
  const double yv2 = av2 - xv * xv;
  t.ab = ab;
  t.xv = xv;
  t.yv = yv2 > 1e-12 * ab2 ? std::sqrt(yv2) : 0.0;
  return t;
}

// Distance at v from a point source at distances da, db from a, b; +inf when the circles do not
// meet or the source's ray to v does not cross the edge ab. The source s = (xs, ys), ys < 0; the
// ray crosses y = 0 at xs + (xv − xs)·(−ys)/(yv − ys), tested without the division. Branch-free
// (the two updates of an edge then overlap); a degenerate triangle has inv_2ab = 0.
inline double pointSourceUpdate(const UpdateTriangle& t, double da, double db) {
  const double inv_2ab = t.inv_2ab;
  const double xs = (da * da - db * db + double(t.ab2)) * inv_2ab;
  const double ys2 = da * da - xs * xs;
  const double ys = -std::sqrt(std::max(ys2, 0.0));
  const double dx = double(t.xv) - xs, dy = double(t.yv) - ys;  // dy > 0
  const double r = std::sqrt(dx * dx + dy * dy);
  const double crossing = (xs * dy - dx * ys) * inv_2ab;        // (crossing abscissa) · dy / (2 ab)
  const bool valid = (inv_2ab > 0.0) & (ys2 >= 0.0) & (crossing >= 0.0) & (crossing <= 0.5 * dy);
  return valid ? r : std::numeric_limits<double>::infinity();
}

// Asks for the cache lines of [begin, end) ahead of their use.
template <class T>
void prefetchRange(const T* begin, const T* end) {
  for (const char *p = reinterpret_cast<const char*>(begin), *q = reinterpret_cast<const char*>(end); p < q; p += 64)
    __builtin_prefetch(p);
}

}  // namespace

struct RefinedGeodesicSolver::Impl {
  const SurfelSet* surfels;
  const SurfelGraph* graph;
  // The solver numbers the surfels in Morton order (order[i] is the input index of its vertex i,
  // rank the inverse): a run reads each vertex's edges and fan once, and a front that moves
  // through space then moves through memory too. Distances are handed back in input order.
  std::vector<uint32_t> order, rank;
  // Fan of w (while building): slots fan_offsets[w] .. fan_offsets[w+1], its nearest neighbours
  // sorted by angle about n_w; slot k holds the triangle (corner, next corner, w), degenerate
  // (inv_2ab = 0) where the two do not span one.
  struct FanSlot {
    uint32_t corner = 0, next_corner = 0;
    UpdateTriangle triangle;
  };
  std::vector<uint32_t> fan_offsets;
  std::vector<FanSlot> fan;
  // Edge e = (u → w), CSR by u, and apart (a run reads it only for the edges it relaxes), when
  // u is in w's fan, copies of w's fan triangles (u, next, w) and (prev, u, w) with their third
  // corners: a run reads them in order, where slots of the fans would be read at random.
  static constexpr uint32_t kNotInFan = 0xFFFFFFFF;
  struct Edge {
    uint32_t target;
    float length;
  };
  struct EdgeTriangles {
    uint32_t next = kNotInFan, prev = kNotInFan;
    UpdateTriangle after, before;  // (u, next, w), (prev, u, w)
  };
  std::vector<uint32_t> edge_offsets;
  std::vector<Edge> edges;
  std::vector<EdgeTriangles> edge_triangles;
  std::vector<double> dist, dist_in_input_order;
  // Scratch of a run, one vertex's edges long (the largest degree).
  struct TriangleJob {
    const UpdateTriangle* triangle;
    double da, db;
    uint32_t edge;  // index into open_edges
  };
  std::vector<uint32_t> open_edges;
  std::vector<double> open_candidates;
  std::vector<TriangleJob> triangle_jobs;
  RadixHeapQueue radix;
  BucketQueue buckets;
  bool use_buckets = false;

  void number() {
    const std::size_t n = graph->vertexCount();
    order = mortonOrder(surfels->position);
    rank.resize(n);
    for (std::size_t i = 0; i < n; ++i) rank[order[i]] = static_cast<uint32_t>(i);
  }
  uint32_t degree(uint32_t v) const { return graph->offsets[order[v] + 1] - graph->offsets[order[v]]; }

  void buildFans(int fan_size) {
    const std::size_t n = graph->vertexCount();
    fan_offsets.assign(n + 1, 0);
    for (std::size_t w = 0; w < n; ++w) fan_offsets[w + 1] = fan_offsets[w] + std::min<uint32_t>(fan_size, degree(w));
    fan.assign(fan_offsets[n], FanSlot{});
#pragma omp parallel
    {
      std::vector<std::pair<double, uint32_t>> by_length, by_angle;
#pragma omp for schedule(dynamic, 1024)
      for (std::size_t w = 0; w < n; ++w) {
        const uint32_t v = order[w];
        by_length.clear();
        for (uint32_t k = graph->offsets[v]; k < graph->offsets[v + 1]; ++k)
          by_length.emplace_back(graph->weights[k], graph->targets[k]);
        const std::size_t m = fan_offsets[w + 1] - fan_offsets[w];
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
          FanSlot& slot = fan[fan_offsets[w] + k];
          slot.corner = rank[a];
          slot.next_corner = rank[b];
          const double gap = (k + 1 < m ? by_angle[k + 1].first : by_angle[0].first + 2.0 * std::numbers::pi) - by_angle[k].first;
          if (m >= 3 && gap < 0.75 * std::numbers::pi)
            slot.triangle = forUpdates(unfold(surfels->position[a], surfels->position[b], surfels->position[v]));
        }
      }
    }
  }

  void buildEdges() {
    const std::size_t n = graph->vertexCount();
    edge_offsets.assign(n + 1, 0);
    uint32_t max_degree = 0;
    for (std::size_t u = 0; u < n; ++u) {
      edge_offsets[u + 1] = edge_offsets[u] + degree(u);
      max_degree = std::max(max_degree, degree(u));
    }
    edges.resize(edge_offsets[n]);
    edge_triangles.assign(edge_offsets[n], EdgeTriangles{});
#pragma omp parallel for schedule(dynamic, 1024)
    for (std::size_t u = 0; u < n; ++u) {
      uint32_t out = edge_offsets[u];
      for (uint32_t e = graph->offsets[order[u]]; e < graph->offsets[order[u] + 1]; ++e, ++out) {
        const uint32_t w = rank[graph->targets[e]];
        edges[out] = {w, static_cast<float>(graph->weights[e])};
        const uint32_t begin = fan_offsets[w], m = fan_offsets[w + 1] - begin;
        for (uint32_t k = 0; k < m; ++k)
          if (fan[begin + k].corner == u) {
            const FanSlot& after = fan[begin + k];
            const FanSlot& before = fan[begin + (k == 0 ? m - 1 : k - 1)];
            edge_triangles[out] = {after.next_corner, before.corner, after.triangle, before.triangle};
          }
      }
    }
    std::vector<FanSlot>().swap(fan);
    std::vector<uint32_t>().swap(fan_offsets);
    open_edges.assign(max_degree, 0);
    open_candidates.assign(max_degree, 0.0);
    triangle_jobs.assign(2 * std::size_t{max_degree}, TriangleJob{});
  }

  // A triangle update can beat both of its corners and so fall below the key being scanned;
  // it is clamped to that key, which keeps the keys monotone (the clamp only ever raises a
  // distance, and only where the update would have been non-causal). A corner of a fan triangle
  // counts as known when its distance is at most the key being scanned. With Dial's buckets the
  // keys of one bucket (one shortest edge wide) are taken in any order, as in the "untidy" queue
  // of fast marching (Yatziv, Bartesaghi & Sapiro 2006): an edge cannot improve a key of its own
  // bucket, a triangle update can, and the vertex it improves is then scanned again.
  template <class Queue>
  void solve(Queue& queue, uint32_t source) {
    const uint32_t* offsets = edge_offsets.data();
    const Edge* edge = edges.data();
    const EdgeTriangles* triangles = edge_triangles.data();
    double* d_of = dist.data();
    uint32_t* open = open_edges.data();
    double* candidate = open_candidates.data();
    TriangleJob* job = triangle_jobs.data();
    queue.clear();
    queue.push(0.0, source);
    while (!queue.empty()) {
      const auto [d, u] = queue.pop();
      if (d != d_of[u]) continue;
      if constexpr (std::is_same_v<Queue, BucketQueue>) {
        uint32_t next;  // the vertex scanned next, unless a push comes first
        if (queue.peekSameBucket(next)) {
          prefetchRange(edge + offsets[next], edge + offsets[next + 1]);
          prefetchRange(triangles + offsets[next], triangles + offsets[next + 1]);
        }
      }
      // Three passes without a data-dependent branch, then the relaxation: (1) the edges to
      // vertices not yet known (half lead back into the known region, at random); (2) their
      // edge candidates and the fan triangles whose other corner is known; (3) those updates.
      uint32_t open_count = 0;
      for (uint32_t e = offsets[u], end = offsets[u + 1]; e < end; ++e) {
        open[open_count] = e;
        open_count += d_of[edge[e].target] > d;
      }
      uint32_t job_count = 0;
      for (uint32_t k = 0; k < open_count; ++k) {
        candidate[k] = d + edge[open[k]].length;
        const EdgeTriangles& t = triangles[open[k]];
        if (t.next == kNotInFan) continue;
        const double d_next = d_of[t.next], d_prev = d_of[t.prev];
        job[job_count] = {&t.after, d, d_next, k};
        job_count += d_next <= d;
        job[job_count] = {&t.before, d_prev, d, k};
        job_count += d_prev <= d;
      }
      for (uint32_t j = 0; j < job_count; ++j) {
        const uint32_t k = job[j].edge;
        candidate[k] = std::min(candidate[k], pointSourceUpdate(*job[j].triangle, job[j].da, job[j].db));
      }
      for (uint32_t k = 0; k < open_count; ++k) {
        const uint32_t w = edge[open[k]].target;
        const double c = std::max(d, candidate[k]);
        if (c < d_of[w]) {
          d_of[w] = c;
          queue.push(c, w);
        }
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
  impl_->number();
  impl_->buildFans(std::clamp(options.fan_size, 3, 64));
  impl_->buildEdges();
  impl_->dist.assign(graph.vertexCount(), std::numeric_limits<double>::infinity());
  impl_->dist_in_input_order.assign(graph.vertexCount(), std::numeric_limits<double>::infinity());
  if (!graph.weights.empty()) {
    const auto [shortest, longest] = std::minmax_element(graph.weights.begin(), graph.weights.end());
    impl_->use_buckets = impl_->buckets.configure(*shortest, *longest);
  }
}
RefinedGeodesicSolver::~RefinedGeodesicSolver() = default;
RefinedGeodesicSolver::RefinedGeodesicSolver(RefinedGeodesicSolver&&) noexcept = default;
RefinedGeodesicSolver& RefinedGeodesicSolver::operator=(RefinedGeodesicSolver&&) noexcept = default;

std::span<const double> RefinedGeodesicSolver::run(uint32_t source) {
  Impl& s = *impl_;
  std::fill(s.dist.begin(), s.dist.end(), std::numeric_limits<double>::infinity());
  const uint32_t start = s.rank[source];
  s.dist[start] = 0.0;
  if (s.use_buckets) {
    s.solve(s.buckets, start);
  } else {
    s.solve(s.radix, start);
  }
  for (std::size_t i = 0; i < s.dist.size(); ++i) s.dist_in_input_order[i] = s.dist[s.rank[i]];
  return s.dist_in_input_order;
}

std::span<const double> RefinedGeodesicSolver::distances() const { return impl_->dist_in_input_order; }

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
