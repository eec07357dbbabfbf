// Normal estimation after Hoppe, DeRose, Duchamp, McDonald, Stuetzle 1992, "Surface
// reconstruction from unorganized points": the PCA normal of the k nearest neighbours, oriented
// by propagation along a spanning tree of the neighbour graph that maximises |n_i . n_j| (Prim),
// each connected component seeded at its highest point (largest z) with its normal made to
// point +z. Departures: the graph is the symmetrised kNN graph alone (no Euclidean MST added),
// and a final global flip makes sum_i (p_i - centroid) . n_i >= 0, outward for closed shapes.
#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>

#include "surfelwave/prep.h"
#include "util/knn.h"
#include "util/plane_fit.h"

namespace surfelwave {
namespace {

constexpr uint32_t kNone = 0xFFFFFFFFu;

// Max-heap of vertex indices by key (ties: lower index first); keys only increase.
class PrimHeap {
 public:
  PrimHeap(const std::vector<double>& key, std::size_t n) : key_(key), slot_(n, kNone) {}

  bool empty() const { return heap_.empty(); }
  bool contains(uint32_t v) const { return slot_[v] != kNone; }

  void push(uint32_t v) {
    slot_[v] = static_cast<uint32_t>(heap_.size());
    heap_.push_back(v);
    siftUp(heap_.size() - 1);
  }

  void increased(uint32_t v) { siftUp(slot_[v]); }

  uint32_t pop() {
    const uint32_t top = heap_[0];
    slot_[top] = kNone;
    const uint32_t last = heap_.back();
    heap_.pop_back();
    if (!heap_.empty()) {
      heap_[0] = last;
      slot_[last] = 0;
      siftDown(0);
    }
    return top;
  }

 private:
  bool above(uint32_t a, uint32_t b) const { return key_[a] > key_[b] || (key_[a] == key_[b] && a < b); }

  void siftUp(std::size_t pos) {
    const uint32_t item = heap_[pos];
    while (pos > 0) {
      const std::size_t parent = (pos - 1) / 2;
      if (!above(item, heap_[parent])) break;
      heap_[pos] = heap_[parent];
      slot_[heap_[pos]] = static_cast<uint32_t>(pos);
      pos = parent;
    }
    heap_[pos] = item;
    slot_[item] = static_cast<uint32_t>(pos);
  }

  void siftDown(std::size_t pos) {
    const uint32_t item = heap_[pos];
    const std::size_t n = heap_.size();
    while (true) {
      std::size_t child = 2 * pos + 1;
      if (child >= n) break;
      if (child + 1 < n && above(heap_[child + 1], heap_[child])) ++child;
      if (!above(heap_[child], item)) break;
      heap_[pos] = heap_[child];
      slot_[heap_[pos]] = static_cast<uint32_t>(pos);
      pos = child;
    }
    heap_[pos] = item;
    slot_[item] = static_cast<uint32_t>(pos);
  }

  const std::vector<double>& key_;
  std::vector<uint32_t> heap_;
  std::vector<uint32_t> slot_;
};

}  // namespace

Status estimateNormals(SurfelSet& surfels, const NormalOptions& options) {
  if (options.neighbours < 3)
    return Status(ErrorCode::kInvalidArgument, "estimateNormals: neighbours must be at least 3");
  const std::size_t n = surfels.size();
  if (n < 3)
    return Status(ErrorCode::kInvalidArgument, "estimateNormals: needs at least 3 surfels, got " + std::to_string(n));
  const std::size_t k = std::min(static_cast<std::size_t>(options.neighbours), n);  // including the point itself
  const std::vector<Eigen::Vector3d>& p = surfels.position;
  const PointKdTree tree(p);

  std::vector<uint32_t> neighbours(n * k);
  std::vector<Eigen::Vector3d> normal(n);
  const auto m = static_cast<std::ptrdiff_t>(n);
#pragma omp parallel
  {
    std::vector<double> dist2(k);
#pragma omp for schedule(static)
    for (std::ptrdiff_t i = 0; i < m; ++i) {
      uint32_t* nb = &neighbours[static_cast<std::size_t>(i) * k];
      tree.knn(p[i], k, nb, dist2.data());
      fitPlaneNormal(p, nb, k, normal[i]);
    }
  }

  // Symmetrised neighbour graph in compressed rows (duplicates are harmless to Prim).
  std::vector<std::size_t> row(n + 1, 0);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t a = 0; a < k; ++a) {
      const uint32_t j = neighbours[i * k + a];
      if (j == i) continue;
      ++row[i + 1];
      ++row[j + 1];
    }
  std::partial_sum(row.begin(), row.end(), row.begin());
  std::vector<uint32_t> adjacent(row[n]);
  {
    std::vector<std::size_t> fill(row.begin(), row.end() - 1);
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t a = 0; a < k; ++a) {
        const uint32_t j = neighbours[i * k + a];
        if (j == i) continue;
        adjacent[fill[i]++] = j;
        adjacent[fill[j]++] = static_cast<uint32_t>(i);
      }
  }
  neighbours = {};

  std::vector<uint32_t> by_height(n);
  std::iota(by_height.begin(), by_height.end(), 0u);
  std::sort(by_height.begin(), by_height.end(),
            [&](uint32_t a, uint32_t b) { return p[a].z() > p[b].z() || (p[a].z() == p[b].z() && a < b); });
  std::vector<double> key(n, -1.0);
  std::vector<uint32_t> parent(n, kNone);
  std::vector<uint8_t> done(n, 0);
  PrimHeap heap(key, n);
  for (uint32_t seed : by_height) {
    if (done[seed]) continue;
    if (normal[seed].z() < 0.0) normal[seed] = -normal[seed];
    key[seed] = 2.0;
    heap.push(seed);
    while (!heap.empty()) {
      const uint32_t v = heap.pop();
      done[v] = 1;
      if (parent[v] != kNone && normal[parent[v]].dot(normal[v]) < 0.0) normal[v] = -normal[v];
      for (std::size_t e = row[v]; e < row[v + 1]; ++e) {
        const uint32_t u = adjacent[e];
        if (done[u]) continue;
        const double w = std::abs(normal[v].dot(normal[u]));
        if (!heap.contains(u)) {
          key[u] = w;
          parent[u] = v;
          heap.push(u);
        } else if (w > key[u]) {
          key[u] = w;
          parent[u] = v;
          heap.increased(u);
        }
      }
    }
  }

  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& q : p) centroid += q;
  centroid /= static_cast<double>(n);
  double outward = 0.0;
  for (std::size_t i = 0; i < n; ++i) outward += (p[i] - centroid).dot(normal[i]);
  if (outward < 0.0)
    for (Eigen::Vector3d& q : normal) q = -q;
  surfels.normal = std::move(normal);
  return Status();
}

}  // namespace surfelwave
