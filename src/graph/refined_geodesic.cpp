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
// As the solver reads it: 1 / (2 ab) (NaN where the triangle is degenerate, which fails every
// test of the update) and ab², in float, which keeps a run's memory traffic low; the rounding
// moves an update by about 1e-7 of its value.
struct UpdateTriangle {
  float inv_2ab = std::numeric_limits<float>::quiet_NaN(), ab2 = 0.0f, xv = 0.0f, yv = 0.0f;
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
// ray crosses y = 0 at xs + (xv − xs)·(−ys)/(yv − ys), tested without the division. Branch-free:
// where the circles do not meet the square root is NaN, as is 1 / (2 ab) of a degenerate
// triangle, and NaN fails the crossing test (the file is built with -fno-math-errno).
inline double pointSourceUpdate(const UpdateTriangle& t, double da, double db) {
  const double inv_2ab = t.inv_2ab;
  const double xs = (da * da - db * db + double(t.ab2)) * inv_2ab;
  const double ys = -std::sqrt(da * da - xs * xs);
  const double dx = double(t.xv) - xs, dy = double(t.yv) - ys;  // dy > 0
  const double r = std::sqrt(dx * dx + dy * dy);
  const double crossing = (xs * dy - dx * ys) * inv_2ab;        // (crossing abscissa) · dy / (2 ab)
  const bool valid = (crossing >= 0.0) & (crossing <= 0.5 * dy);
  return valid ? r : std::numeric_limits<double>::infinity();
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
  // Edge e = (u → w), CSR by u, the edges whose u is in w's fan first. The j-th of those has,
  // at entry triangle_offsets[u] + j and apart (a run reads them only for the edges it relaxes),
  // copies of w's fan triangles (u, next, w) and (prev, u, w) with their third corners: a run
  // reads them in order, where slots of the fans would be read at random. Entry 0 stands for
  // every edge whose u is not in w's fan (most of them where the degree exceeds the fan size):
  // its corners are the vertex n, whose distance stays +inf.
  struct Edge {
    uint32_t target;
    float length;
  };
  struct EdgeTriangles {
    uint32_t next, prev;
    UpdateTriangle after, before;  // (u, next, w), (prev, u, w)
  };
  std::vector<uint32_t> edge_offsets, triangle_offsets;
  std::vector<Edge> edges;
  std::vector<EdgeTriangles> edge_triangles;
  // Asking for a batch's edges ahead pays only when they are not in the cache already, and costs
  // ~5 % when they are (measured: 134k surfels 36 → 32 ms, lion 1.22 → 1.30 ms).
  static constexpr std::size_t kCachedEdgeBytes = std::size_t{8} << 20;
  bool prefetch_edges = false;
  std::vector<double> dist, dist_in_input_order;  // dist has the extra vertex n
  // Scratch of a run, kept between runs: the entries being scanned; per edge out of them to a
  // vertex not yet known, the edge, the key of its vertex and its candidate; per fan triangle of
  // such an edge whose other corner is known, that corner's distance and which triangle it is.
  struct TriangleJob {
    double other;
    uint32_t triangle;  // 2 · entry of edge_triangles + (0: after, 1: before)
    uint32_t open;      // index into open_edges
  };
  std::vector<std::pair<double, uint32_t>> batch;
  std::vector<uint32_t> open_edges, open_entries;
  std::vector<double> open_keys, open_candidates;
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

  // The fan slot of w whose corner is u, or none.
  const FanSlot* slotOf(uint32_t u, uint32_t w) const {
    for (uint32_t k = fan_offsets[w]; k < fan_offsets[w + 1]; ++k)
      if (fan[k].corner == u) return &fan[k];
    return nullptr;
  }

  void buildEdges() {
    const std::size_t n = graph->vertexCount();
    edge_offsets.assign(n + 1, 0);
    triangle_offsets.assign(n + 1, 0);
    for (std::size_t u = 0; u < n; ++u) edge_offsets[u + 1] = edge_offsets[u] + degree(u);
#pragma omp parallel for schedule(dynamic, 1024)
    for (std::size_t u = 0; u < n; ++u) {
      uint32_t count = 0;
      for (uint32_t e = graph->offsets[order[u]]; e < graph->offsets[order[u] + 1]; ++e)
        count += slotOf(static_cast<uint32_t>(u), rank[graph->targets[e]]) != nullptr;
      triangle_offsets[u + 1] = count;
    }
    triangle_offsets[0] = 1;
    for (std::size_t u = 0; u < n; ++u) triangle_offsets[u + 1] += triangle_offsets[u];
    edges.resize(edge_offsets[n]);
    const uint32_t none = static_cast<uint32_t>(n);
    edge_triangles.assign(triangle_offsets[n], EdgeTriangles{none, none, {}, {}});
#pragma omp parallel for schedule(dynamic, 1024)
    for (std::size_t u = 0; u < n; ++u) {
      uint32_t in_fan = edge_offsets[u], entry = triangle_offsets[u];
      uint32_t not_in_fan = in_fan + (triangle_offsets[u + 1] - entry);
      for (uint32_t e = graph->offsets[order[u]]; e < graph->offsets[order[u] + 1]; ++e) {
        const uint32_t w = rank[graph->targets[e]];
        const Edge edge{w, static_cast<float>(graph->weights[e])};
        if (const FanSlot* after = slotOf(static_cast<uint32_t>(u), w)) {
          const FanSlot* before = after == &fan[fan_offsets[w]] ? &fan[fan_offsets[w + 1] - 1] : after - 1;
          edge_triangles[entry++] = {after->next_corner, before->corner, after->triangle, before->triangle};
          edges[in_fan++] = edge;
        } else {
          edges[not_in_fan++] = edge;
        }
      }
    }
    std::vector<FanSlot>().swap(fan);
    std::vector<uint32_t>().swap(fan_offsets);
    prefetch_edges = edges.size() * sizeof(Edge) > kCachedEdgeBytes;
  }

  // A triangle update can beat both of its corners and so fall below the key being scanned;
  // it is clamped to that key, which keeps the keys monotone (the clamp only ever raises a
  // distance, and only where the update would have been non-causal). A corner of a fan triangle
  // counts as known when its distance is at most the key being scanned. With Dial's buckets the
  // keys of one bucket (one shortest edge wide) are scanned together, as in the "untidy" queue
  // of fast marching (Yatziv, Bartesaghi & Sapiro 2006): an edge cannot improve a key of its own
  // bucket, a triangle update can, and the vertex it improves is then scanned again with the
  // bucket's next batch. The radix heap yields one entry at a time.
  template <class Queue>
  void solve(Queue& queue, uint32_t source) {
    const uint32_t* offsets = edge_offsets.data();
    const Edge* edge = edges.data();
    const EdgeTriangles* triangles = edge_triangles.data();
    double* d_of = dist.data();
    queue.clear();
    queue.push(0.0, source);
    while (!queue.empty()) {
      if constexpr (std::is_same_v<Queue, BucketQueue>) {
        queue.takeLowestBucket(batch);
      } else {
        batch.assign(1, queue.pop());
      }
      std::size_t edge_count = 0;
      for (const auto& [d, u] : batch) {
        edge_count += offsets[u + 1] - offsets[u];
        if (prefetch_edges) prefetchRange(edge + offsets[u], edge + offsets[u + 1]);
      }
      if (open_edges.size() < edge_count) {
        open_edges.resize(edge_count);
        open_entries.resize(edge_count);
        open_keys.resize(edge_count);
        open_candidates.resize(edge_count);
        triangle_jobs.resize(2 * edge_count);
      }
      uint32_t* open = open_edges.data();
      uint32_t* open_entry = open_entries.data();
      double* key = open_keys.data();
      double* candidate = open_candidates.data();
      TriangleJob* job = triangle_jobs.data();
      // Passes without a data-dependent branch over the whole batch, so that the updates of many
      // vertices overlap: (1) the edges to vertices not yet known (half lead back into the known
      // region, at random); (2) their edge candidates and the fan triangles whose other corner is
      // known; (3) those updates; (4) the relaxation, then the pushes.
      uint32_t open_count = 0;
      for (const auto& [d, u] : batch) {
        if (d != d_of[u]) continue;
        const uint32_t first_entry = triangle_offsets[u], entries = triangle_offsets[u + 1] - first_entry;
        prefetchRange(triangles + first_entry, triangles + first_entry + entries);
        for (uint32_t e = offsets[u], end = offsets[u + 1]; e < end; ++e) {
          const uint32_t j = e - offsets[u];
          open[open_count] = e;
          open_entry[open_count] = j < entries ? first_entry + j : 0;
          key[open_count] = d;
          open_count += d_of[edge[e].target] > d;
        }
      }
      uint32_t job_count = 0;
      for (uint32_t k = 0; k < open_count; ++k) {
        const double d = key[k];
        candidate[k] = d + edge[open[k]].length;
        const uint32_t entry = open_entry[k];
        const EdgeTriangles& t = triangles[entry];
        const double d_next = d_of[t.next], d_prev = d_of[t.prev];
        job[job_count] = {d_next, 2 * entry, k};
        job_count += d_next <= d;
        job[job_count] = {d_prev, 2 * entry + 1, k};
        job_count += d_prev <= d;
      }
      for (uint32_t j = 0; j < job_count; ++j) {
        const uint32_t k = job[j].open;
        const EdgeTriangles& t = triangles[job[j].triangle / 2];
        const bool before = job[j].triangle % 2 == 1;
        const double d = key[k], da = before ? job[j].other : d, db = before ? d : job[j].other;
        candidate[k] = std::min(candidate[k], pointSourceUpdate(before ? t.before : t.after, da, db));
      }
      uint32_t improved = 0;  // open[0 .. improved) become the improved vertices
      for (uint32_t k = 0; k < open_count; ++k) {
        const uint32_t w = edge[open[k]].target;
        const double c = std::max(key[k], candidate[k]), old = d_of[w];
        d_of[w] = std::min(old, c);
        open[improved] = w;
        candidate[improved] = c;
        improved += c < old;
      }
      for (uint32_t k = 0; k < improved; ++k) queue.push(candidate[k], open[k]);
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
  impl_->dist.assign(graph.vertexCount() + 1, std::numeric_limits<double>::infinity());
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
  for (std::size_t i = 0; i < s.rank.size(); ++i) s.dist_in_input_order[i] = s.dist[s.rank[i]];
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
