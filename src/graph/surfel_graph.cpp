// The extended spheres-of-influence graph of Darom et al. 2006, §2: spheres of the surfel radii,
// edges pruned by the angle between normals, weighted by Euclidean length, stored as CSR.
// Beyond the paper: a disconnected graph is bridged by Borůvka steps over the shortest segments
// between components (reported), or refused, instead of passing infinite distances on.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>
#include <numeric>
#include <omp.h>

#include "surfelwave/geodesic.h"
#include "util/huge_pages.h"
#include "util/knn.h"

namespace surfelwave {
namespace {

// Below this many surfels a second thread costs more in start-up and joins than it saves.
constexpr std::size_t kParallelMin = 16384;

struct Edge {
  uint32_t a, b;
  double length;
};

// nanoflann result set: the nearest point whose component label differs from `own`.
class NearestOutside {
 public:
  NearestOutside(const std::vector<uint32_t>& labels, uint32_t own) : labels_(labels), own_(own) {}
  std::size_t size() const { return found_ ? 1 : 0; }
  bool full() const { return found_; }
  double worstDist() const { return best_; }
  bool addPoint(double dist2, uint32_t index) {
    if (labels_[index] != own_ && (dist2 < best_ || (dist2 == best_ && index < index_))) {
      best_ = dist2;
      index_ = index;
      found_ = true;
    }
    return true;
  }
  uint32_t index() const { return index_; }
  double dist2() const { return best_; }

 private:
  const std::vector<uint32_t>& labels_;
  uint32_t own_;
  double best_ = std::numeric_limits<double>::max();
  uint32_t index_ = std::numeric_limits<uint32_t>::max();
  bool found_ = false;
};

// CSR of the union of the edge blocks, rows sorted by target. Thread t owns the rows of one
// index range and scans every edge for them, so rows fill in edge order whatever the thread
// count, without atomics.
SurfelGraph csrFromEdges(std::size_t n, const std::vector<std::vector<Edge>>& blocks) {
  SurfelGraph g;
  g.offsets.assign(n + 1, 0);
  const int threads = n >= kParallelMin ? omp_get_max_threads() : 1;
#pragma omp parallel num_threads(threads)
  {
    const int t = omp_get_thread_num(), team = omp_get_num_threads();
    const uint32_t lo = static_cast<uint32_t>(n * t / team), hi = static_cast<uint32_t>(n * (t + 1) / team);
    uint32_t* degree = g.offsets.data() + 1;
    for (const auto& edges : blocks)
      for (const Edge& e : edges) {
        if (e.a >= lo && e.a < hi) ++degree[e.a];
        if (e.b >= lo && e.b < hi) ++degree[e.b];
      }
#pragma omp barrier
#pragma omp single
    {
      std::partial_sum(g.offsets.begin(), g.offsets.end(), g.offsets.begin());
      resizeHuge(g.targets, g.offsets[n]);
      resizeHuge(g.weights, g.offsets[n]);
    }
    std::vector<uint32_t> fill(g.offsets.begin() + lo, g.offsets.begin() + hi);
    for (const auto& edges : blocks)
      for (const Edge& e : edges) {
        if (e.a >= lo && e.a < hi) {
          const uint32_t at = fill[e.a - lo]++;
          g.targets[at] = e.b;
          g.weights[at] = e.length;
        }
        if (e.b >= lo && e.b < hi) {
          const uint32_t at = fill[e.b - lo]++;
          g.targets[at] = e.a;
          g.weights[at] = e.length;
        }
      }
    // Rows arrive nearly sorted (edges come in surfel order): insertion sort on target/weight pairs.
    for (uint32_t i = lo; i < hi; ++i) {
      const uint32_t begin = g.offsets[i], end = g.offsets[i + 1];
      for (uint32_t k = begin + 1; k < end; ++k) {
        const uint32_t target = g.targets[k];
        const double w = g.weights[k];
        uint32_t m = k;
        for (; m > begin && g.targets[m - 1] > target; --m) {
          g.targets[m] = g.targets[m - 1];
          g.weights[m] = g.weights[m - 1];
        }
        g.targets[m] = target;
        g.weights[m] = w;
      }
    }
  }
  return g;
}

// Component labels from the edge blocks by union-find, numbered by lowest member index (the
// same labels componentLabels gives on the CSR), so the CSR is built once, after any bridging.
std::vector<uint32_t> componentLabelsOfEdges(std::size_t n, const std::vector<std::vector<Edge>>& blocks,
                                             std::size_t* count) {
  std::vector<uint32_t> parent(n);
  std::iota(parent.begin(), parent.end(), 0u);
  auto find = [&](uint32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (const auto& edges : blocks)
    for (const Edge& e : edges) {
      const uint32_t a = find(e.a), b = find(e.b);
      if (a != b) parent[std::max(a, b)] = std::min(a, b);
    }
  std::vector<uint32_t> labels(n);
  uint32_t next = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const uint32_t root = find(static_cast<uint32_t>(i));
    labels[i] = root == i ? next++ : labels[root];
  }
  *count = next;
  return labels;
}

// Adds Borůvka bridges until the graph is connected; returns how many were added.
std::size_t bridgeComponents(const SurfelSet& surfels, const PointKdTree& tree, std::vector<Edge>& edges,
                             std::vector<uint32_t> labels, std::size_t count) {
  const std::size_t n = surfels.size();
  std::size_t bridges = 0;
  while (count > 1) {
    // The largest component needs no outgoing bridge of its own: every other one reaches out.
    std::vector<std::size_t> sizes(count, 0);
    for (uint32_t l : labels) ++sizes[l];
    const uint32_t largest = static_cast<uint32_t>(std::max_element(sizes.begin(), sizes.end()) - sizes.begin());
    std::vector<Edge> best(count, Edge{0, 0, std::numeric_limits<double>::infinity()});
#pragma omp parallel
    {
      std::vector<Edge> local(count, Edge{0, 0, std::numeric_limits<double>::infinity()});
#pragma omp for schedule(dynamic, 256) nowait
      for (std::size_t i = 0; i < n; ++i) {
        if (labels[i] == largest) continue;
        NearestOutside result(labels, labels[i]);
        tree.search(surfels.position[i], result);
        const double length = std::sqrt(result.dist2());
        Edge& b = local[labels[i]];
        const Edge candidate{static_cast<uint32_t>(i), result.index(), length};
        if (candidate.length < b.length || (candidate.length == b.length && candidate.a < b.a)) b = candidate;
      }
#pragma omp critical
      for (std::size_t c = 0; c < count; ++c) {
        const Edge& e = local[c];
        if (e.length < best[c].length || (e.length == best[c].length && e.a < best[c].a)) best[c] = e;
      }
    }
    // Union the chosen bridges (deterministic: component order), skipping ones that close a cycle.
    std::vector<uint32_t> parent(count);
    std::iota(parent.begin(), parent.end(), 0u);
    auto find = [&](uint32_t x) {
      while (parent[x] != x) x = parent[x] = parent[parent[x]];
      return x;
    };
    for (std::size_t c = 0; c < count; ++c) {
      if (c == largest || !std::isfinite(best[c].length)) continue;
      const uint32_t ra = find(labels[best[c].a]), rb = find(labels[best[c].b]);
      if (ra == rb) continue;
      parent[std::max(ra, rb)] = std::min(ra, rb);
      edges.push_back(best[c]);
      ++bridges;
    }
    std::vector<uint32_t> relabel(count, std::numeric_limits<uint32_t>::max());
    std::size_t next = 0;
    for (std::size_t c = 0; c < count; ++c) {
      const uint32_t r = find(static_cast<uint32_t>(c));
      if (relabel[r] == std::numeric_limits<uint32_t>::max()) relabel[r] = static_cast<uint32_t>(next++);
    }
    for (uint32_t& l : labels) l = relabel[find(l)];
    count = next;
  }
  return bridges;
}

}  // namespace

std::vector<uint32_t> componentLabels(const SurfelGraph& graph, std::size_t* count) {
  const std::size_t n = graph.vertexCount();
  constexpr uint32_t kUnset = std::numeric_limits<uint32_t>::max();
  std::vector<uint32_t> labels(n, kUnset), stack;
  uint32_t next = 0;
  for (std::size_t s = 0; s < n; ++s) {
    if (labels[s] != kUnset) continue;
    labels[s] = next;
    stack.push_back(static_cast<uint32_t>(s));
    while (!stack.empty()) {
      const uint32_t v = stack.back();
      stack.pop_back();
      for (uint32_t w : graph.neighbours(v))
        if (labels[w] == kUnset) {
          labels[w] = next;
          stack.push_back(w);
        }
    }
    ++next;
  }
  if (count) *count = next;
  return labels;
}

Result<SurfelGraph> buildSurfelGraph(const SurfelSet& surfels, const SurfelGraphOptions& options,
                                     SurfelGraphReport* report) {
  const auto start = std::chrono::steady_clock::now();
  const std::size_t n = surfels.size();
  if (n < 2) return Status(ErrorCode::kInvalidArgument, "surfel graph: needs at least 2 surfels, got " + std::to_string(n));
  if (!surfels.hasRadii())
    return Status(ErrorCode::kMissingProperty, "surfel graph: the surfels have no radii (estimate them first)");
  if (n >= std::numeric_limits<uint32_t>::max() / 64)
    return Status(ErrorCode::kInvalidArgument, "surfel graph: too many surfels");
  if (!(options.radius_scale > 0.0))
    return Status(ErrorCode::kInvalidArgument, "surfel graph: radius_scale must be positive");

  for (double r : surfels.radius)
    if (!(r >= 0.0) || !std::isfinite(r))
      return Status(ErrorCode::kInvalidArgument, "surfel graph: radii must be finite and non-negative");
  const double scale = options.radius_scale;
  const double cos_limit = std::cos(options.max_normal_angle_deg * std::numbers::pi / 180.0);
  const bool test_normals = surfels.hasNormals();
  const PointKdTree tree(surfels.position);

  // Each pair is found from the surfel with the larger radius (ties: the lower index), whose
  // ball of radius 2·s·r covers the pair's reach s·(r_i + r_j); so one outsized radius does not
  // widen every query. Each thread scans one contiguous block of surfels, and the blocks are
  // concatenated in order: the edge list is the same whatever the thread count.
  const int threads = n >= kParallelMin ? omp_get_max_threads() : 1;
  std::vector<std::vector<Edge>> block_edges(threads);
  std::size_t pruned = 0;
#pragma omp parallel num_threads(threads) reduction(+ : pruned)
  {
    const int t = omp_get_thread_num(), team = omp_get_num_threads();
    const std::size_t begin = n * t / team, end = n * (t + 1) / team;
    std::vector<std::pair<uint32_t, double>> found;
    std::vector<Edge>& mine = block_edges[t];
    reserveHuge(mine, 16 * (end - begin));
    for (uint32_t i = static_cast<uint32_t>(begin); i < end; ++i) {
      const Eigen::Vector3d& p = surfels.position[i];
      const double r_i = surfels.radius[i];
      tree.radius(p, 2.0 * scale * r_i * (1.0 + 1e-12), found);  // nanoflann's ball is open
      if (mine.size() + found.size() > mine.capacity()) reserveHuge(mine, 2 * mine.capacity() + found.size());
      const std::size_t first = mine.size();
      for (const auto& [j, dist2] : found) {
        const double r_j = surfels.radius[j];
        if (j == i || r_j > r_i || (r_j == r_i && j < i)) continue;
        const double reach = scale * (r_i + r_j);
        if (dist2 > reach * reach) continue;
        if (test_normals && surfels.normal[i].dot(surfels.normal[j]) <= cos_limit) {
          ++pruned;
          continue;
        }
        mine.push_back({i, j, std::sqrt(dist2)});
      }
      std::sort(mine.begin() + first, mine.end(), [](const Edge& x, const Edge& y) { return x.b < y.b; });
    }
  }
  std::size_t count = 0;
  std::vector<uint32_t> labels = componentLabelsOfEdges(n, block_edges, &count);
  std::vector<std::size_t> sizes(count, 0);
  for (uint32_t l : labels) ++sizes[l];
  std::sort(sizes.rbegin(), sizes.rend());

  std::size_t bridges = 0;
  if (count > 1) {
    if (options.components == ComponentPolicy::kError)
      return Status(ErrorCode::kDisconnected,
                    "surfel graph: the surfels fall apart into " + std::to_string(count) +
                        " pieces (largest " + std::to_string(sizes[0]) + " surfels, next " + std::to_string(sizes[1]) +
                        "); raise the radius scale or bridge the components");
    block_edges.emplace_back();
    bridges = bridgeComponents(surfels, tree, block_edges.back(), std::move(labels), count);
  }
  SurfelGraph graph = csrFromEdges(n, block_edges);
  if (report) {
    report->edges = graph.edgeCount();
    report->pruned_by_normal = pruned;
    report->components = count;
    report->component_sizes = sizes;
    report->bridges = bridges;
    report->ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  }
  return graph;
}

}  // namespace surfelwave
