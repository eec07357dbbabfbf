// The icosahedral hierarchy of ALGORITHMS.md §1.1 (Schröder & Sweldens 1995; nested indexing as in
// Hawkins' library), butterfly stencils (§1.1 "per odd vertex") and the PGC-style 1→4 edge tree
// (§2.1, Khodakovsky et al. 2000) with roots by option R1. The order of everything is fixed in
// icosphere.h. Built level by level from an edge table (ends, left and right triangle) and a
// triangle → side-edge table, both derived from the previous level by the fixed child numbering,
// so no hashing or searching is needed: O(V) time, and only the current level's tables are kept.
// The wing lookup takes the edge (a,c), (b,c), (a,d), (b,d) from the triangle tables, avoiding the
// repeated-edge slip of Hawkins' code (§0.9).
#include "sphere/icosphere.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <deque>
#include <mutex>

namespace surfelwave {
namespace {

using Triangle = std::array<int32_t, 3>;

// Loops shorter than this run on one thread (the fork would cost more than the work).
constexpr std::ptrdiff_t kParallelMin = 1 << 14;

// One level's connectivity while it is being subdivided.
struct LevelEdges {
  std::vector<int32_t> a, b;          // oriented ends
  std::vector<int32_t> left, right;   // triangle with a → b counter-clockwise, and the one with b → a
  std::vector<Triangle> side;         // per triangle: edge of side (p0,p1), (p1,p2), (p2,p0)
  void set(int32_t k, int32_t from, int32_t to, int32_t on_left, int32_t on_right) {
    a[k] = from;
    b[k] = to;
    left[k] = on_left;
    right[k] = on_right;
  }
  void resize(std::size_t edges, std::size_t triangles) {
    a.resize(edges);
    b.resize(edges);
    left.resize(edges);
    right.resize(edges);
    side.resize(triangles);
  }
};

int cornerOf(const Triangle& t, int32_t v) {
  const int i = t[0] == v ? 0 : t[1] == v ? 1 : 2;
  assert(t[i] == v);
  return i;
}

std::vector<Eigen::Vector3d> baseVertices() {
  const double phi = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Eigen::Vector3d> v(12);
  for (int g = 0; g < 3; ++g)
    for (int s2 = 0; s2 < 2; ++s2)
      for (int s1 = 0; s1 < 2; ++s1) {
        const double p[3] = {0.0, s1 ? -1.0 : 1.0, s2 ? -phi : phi};
        Eigen::Vector3d x(p[g % 3], p[(1 + g) % 3], p[(2 + g) % 3]);
        v[4 * g + 2 * s2 + s1] = x.normalized();
      }
  return v;
}

// The 20 faces of the icosahedron in the documented order.
std::vector<Triangle> baseTriangles(const std::vector<Eigen::Vector3d>& v) {
  // Adjacent base vertices are 63.4° apart, the next pairs 116.6°: a dot product above 0 decides.
  auto adjacent = [&](int i, int j) { return v[i].dot(v[j]) > 0.0; };
  std::vector<Triangle> faces;
  for (int32_t i = 0; i < 12; ++i)
    for (int32_t j = i + 1; j < 12; ++j)
      for (int32_t k = j + 1; k < 12; ++k) {
        if (!adjacent(i, j) || !adjacent(j, k) || !adjacent(i, k)) continue;
        if (v[i].dot(v[j].cross(v[k])) > 0.0)
          faces.push_back({i, j, k});
        else
          faces.push_back({i, k, j});
      }
  std::sort(faces.begin(), faces.end());
  assert(faces.size() == 20);
  return faces;
}

LevelEdges baseEdges(const std::vector<Triangle>& faces) {
  std::vector<std::pair<int32_t, int32_t>> pairs;
  for (const Triangle& t : faces)
    for (int i = 0; i < 3; ++i) pairs.emplace_back(std::min(t[i], t[(i + 1) % 3]), std::max(t[i], t[(i + 1) % 3]));
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  assert(pairs.size() == 30);
  LevelEdges e;
  e.resize(pairs.size(), faces.size());
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    e.a[k] = pairs[k].first;
    e.b[k] = pairs[k].second;
  }
  for (int32_t t = 0; t < static_cast<int32_t>(faces.size()); ++t)
    for (int i = 0; i < 3; ++i) {
      const int32_t p = faces[t][i], q = faces[t][(i + 1) % 3];
      const auto it = std::lower_bound(pairs.begin(), pairs.end(), std::make_pair(std::min(p, q), std::max(p, q)));
      const int32_t k = static_cast<int32_t>(it - pairs.begin());
      e.side[t][i] = k;
      (p < q ? e.left : e.right)[k] = t;
    }
  return e;
}

// The apex of the triangle across edge `edge` from triangle `from`.
int32_t apexAcross(const LevelEdges& e, const std::vector<Triangle>& tri, int32_t edge, int32_t from) {
  const int32_t other = e.left[edge] == from ? e.right[edge] : e.left[edge];
  assert(other != from && (e.left[edge] == from || e.right[edge] == from));
  const Triangle& t = tri[other];
  for (int i = 0; i < 3; ++i)
    if (t[i] != e.a[edge] && t[i] != e.b[edge]) return t[i];
  assert(false);
  return -1;
}

// Tree roots (option R1): edge k is owned by its lower end, then ownership moves along directed
// paths until every base vertex owns 2 or 3 edges. Each step takes the lowest-index vertex owning
// more than 3 edges and searches breadth-first (neighbours in edge order) along edges it and the
// vertices reached own, up to the first vertex owning fewer than 3; if no vertex owns more than 3,
// the lowest-index vertex owning fewer than 2 searches backwards along edges owned toward it, up
// to the first vertex owning more than 2. The edges of the path change owner (one step of the
// path each), which moves one edge from the surplus vertex to the deficient one. On the
// icosahedron (planar, 5-regular) such a path always exists, and every step lowers the total
// imbalance, so this terminates.
std::array<std::vector<int32_t>, 12> balanceBaseOwnership(const LevelEdges& e) {
  const int edges = static_cast<int>(e.a.size());
  std::vector<int32_t> owner(e.a);
  std::array<int, 12> count{};
  for (int k = 0; k < edges; ++k) ++count[owner[k]];
  for (;;) {
    int start = -1;
    bool surplus = true;
    for (int v = 0; v < 12 && start < 0; ++v)
      if (count[v] > 3) start = v;
    if (start < 0) {
      surplus = false;
      for (int v = 0; v < 12 && start < 0; ++v)
        if (count[v] < 2) start = v;
    }
    if (start < 0) break;
    // Breadth-first search; via[v] = edge by which v was reached.
    std::array<int, 12> via;
    via.fill(-1);
    std::array<bool, 12> seen{};
    seen[start] = true;
    std::deque<int> queue{start};
    int goal = -1;
    while (!queue.empty() && goal < 0) {
      const int x = queue.front();
      queue.pop_front();
      for (int k = 0; k < edges && goal < 0; ++k) {
        if (e.a[k] != x && e.b[k] != x) continue;
        const int y = e.a[k] == x ? e.b[k] : e.a[k];
        // Forwards: x owns the edge and may hand it to y. Backwards: y owns it and may hand it to x.
        if (seen[y] || owner[k] != (surplus ? x : y)) continue;
        seen[y] = true;
        via[y] = k;
        if (surplus ? count[y] < 3 : count[y] > 2)
          goal = y;
        else
          queue.push_back(y);
      }
    }
    assert(goal >= 0);
    for (int y = goal; y != start;) {
      const int k = via[y];
      const int x = e.a[k] == y ? e.b[k] : e.a[k];
      owner[k] = surplus ? y : x;
      y = x;
    }
    --count[surplus ? start : goal];
    ++count[surplus ? goal : start];
  }
  std::array<std::vector<int32_t>, 12> owned;
  for (int k = 0; k < edges; ++k) owned[owner[k]].push_back(k);
  return owned;
}

}  // namespace

Icosphere::Icosphere(int level) : level_(level) {
  assert(level >= 0 && level <= kMaxLevel);
  vertices_ = baseVertices();
  vertices_.resize(vertexCount(level));
  triangles_.resize(level + 1);
  stencils_.resize(level);
  triangles_[0] = baseTriangles(vertices_);
  LevelEdges edges = baseEdges(triangles_[0]);
  base_ownership_ = balanceBaseOwnership(edges);

  for (int j = 0; j < level; ++j) {
    const std::vector<Triangle>& tri = triangles_[j];
    const int32_t vj = static_cast<int32_t>(vertexCount(j));
    const std::ptrdiff_t edge_count = static_cast<std::ptrdiff_t>(edgeCount(j));
    const std::ptrdiff_t tri_count = static_cast<std::ptrdiff_t>(triangleCount(j));
    std::vector<OddVertexStencil>& st = stencils_[j];
    st.resize(edge_count);
    const bool last = j + 1 == level;
    LevelEdges next;
    if (!last) next.resize(edgeCount(j + 1), triangleCount(j + 1));

#pragma omp parallel for schedule(static) if (edge_count >= kParallelMin)
    for (std::ptrdiff_t k = 0; k < edge_count; ++k) {
      const int32_t a = edges.a[k], b = edges.b[k], left = edges.left[k], right = edges.right[k];
      const int ia = cornerOf(tri[left], a);   // side ia of left is a → b
      const int ib = cornerOf(tri[right], b);  // side ib of right is b → a
      const int32_t c = tri[left][(ia + 2) % 3], d = tri[right][(ib + 2) % 3];
      const int32_t edge_bc = edges.side[left][(ia + 1) % 3], edge_ca = edges.side[left][(ia + 2) % 3];
      const int32_t edge_ad = edges.side[right][(ib + 1) % 3], edge_db = edges.side[right][(ib + 2) % 3];
      vertices_[vj + k] = (vertices_[a] + vertices_[b]).normalized();
      OddVertexStencil& s = st[k];
      s.v0 = a;
      s.v1 = b;
      s.f0 = c;
      s.f1 = d;
      s.w[0] = apexAcross(edges, tri, edge_ca, left);
      s.w[1] = apexAcross(edges, tri, edge_bc, left);
      s.w[2] = apexAcross(edges, tri, edge_ad, right);
      s.w[3] = apexAcross(edges, tri, edge_db, right);
      if (last) continue;
      // The four owned edges of the next level and their triangles (children 4t + corner, 4t + 3).
      const int32_t m = vj + static_cast<int32_t>(k);
      const int32_t e0 = static_cast<int32_t>(4 * k);
      const int32_t lc = 4 * left, rc = 4 * right;
      next.set(e0 + 0, a, m, lc + ia, rc + (ib + 1) % 3);          // (a, m): corner children at a
      next.set(e0 + 1, m, b, lc + (ia + 1) % 3, rc + ib);          // (m, b): corner children at b
      next.set(e0 + 2, vj + edge_bc, vj + edge_ca, lc + 3, lc + (ia + 2) % 3);  // centre | corner c
      next.set(e0 + 3, vj + edge_ad, vj + edge_db, rc + 3, rc + (ib + 2) % 3);  // centre | corner d
    }

    std::vector<Triangle>& fine = triangles_[j + 1];
    fine.resize(triangleCount(j + 1));
#pragma omp parallel for schedule(static) if (tri_count >= kParallelMin)
    for (std::ptrdiff_t t = 0; t < tri_count; ++t) {
      const Triangle& p = tri[t];
      const int32_t m01 = vj + edges.side[t][0], m12 = vj + edges.side[t][1], m20 = vj + edges.side[t][2];
      fine[4 * t + 0] = {p[0], m01, m20};
      fine[4 * t + 1] = {m01, p[1], m12};
      fine[4 * t + 2] = {m20, m12, p[2]};
      fine[4 * t + 3] = {m01, m12, m20};
    }
    if (last) break;

    // Side tables of the next level: every triangle side is written exactly once.
    const std::ptrdiff_t next_edges = static_cast<std::ptrdiff_t>(edgeCount(j + 1));
#pragma omp parallel for schedule(static) if (next_edges >= kParallelMin)
    for (std::ptrdiff_t k = 0; k < next_edges; ++k) {
      const int32_t l = next.left[k], r = next.right[k];
      next.side[l][cornerOf(fine[l], next.a[k])] = static_cast<int32_t>(k);
      next.side[r][cornerOf(fine[r], next.b[k])] = static_cast<int32_t>(k);
    }
    edges = std::move(next);
  }
}

std::shared_ptr<const Icosphere> Icosphere::get(int level) {
  assert(level >= 0 && level <= kMaxLevel);
  static std::array<std::mutex, kMaxLevel + 1> guards;
  static std::array<std::shared_ptr<const Icosphere>, kMaxLevel + 1> cache;
  std::lock_guard<std::mutex> lock(guards[level]);
  if (!cache[level]) cache[level] = std::make_shared<const Icosphere>(level);
  return cache[level];
}

std::span<const OddVertexStencil> Icosphere::stencils(int j) const {
  assert(j >= 0 && j < level_);
  return stencils_[j];
}

const std::vector<std::array<int32_t, 3>>& Icosphere::triangles(int j) const {
  assert(j >= 0 && j <= level_);
  return triangles_[j];
}

CoefficientTree buildCoefficientTree(const Icosphere& sphere) {
  const int level = sphere.level();
  const std::size_t count = Icosphere::vertexCount(level);
  CoefficientTree tree;
  tree.roots.resize(12);
  for (int32_t v = 0; v < 12; ++v) tree.roots[v] = v;
  tree.child_begin.assign(count + 1, 0);
  tree.band.assign(count, 0);
  tree.children.reserve(count - 12);
  const int32_t v0 = static_cast<int32_t>(Icosphere::vertexCount(0));
  for (int32_t v = 0; v < 12; ++v) {
    tree.child_begin[v] = static_cast<int32_t>(tree.children.size());
    if (level >= 1)
      for (int32_t k : sphere.baseOwnership()[v]) tree.children.push_back(v0 + k);
  }
  for (int j = 0; j < level; ++j) {
    const int32_t vj = static_cast<int32_t>(Icosphere::vertexCount(j));
    const int32_t vj1 = static_cast<int32_t>(Icosphere::vertexCount(j + 1));
    const bool leaves = j + 2 > level;  // children would be level-(j+1) coefficients, rows ≥ V_{j+2}
    for (int32_t k = 0; k < vj1 - vj; ++k) {
      tree.child_begin[vj + k] = static_cast<int32_t>(tree.children.size());
      tree.band[vj + k] = static_cast<uint8_t>(j + 1);
      if (leaves) continue;
      for (int32_t c = 0; c < 4; ++c) tree.children.push_back(vj1 + 4 * k + c);
    }
  }
  tree.child_begin[count] = static_cast<int32_t>(tree.children.size());
  assert(tree.children.size() == count - 12);
  return tree;
}

}  // namespace surfelwave
