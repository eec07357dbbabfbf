#include "sphere/icosphere.h"

#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <memory>
#include <vector>

namespace surfelwave {
namespace {

constexpr int kTestLevel = 8;

// Directed half-edges from → to, each with the apex of the triangle in which from → to runs
// counter-clockwise, grouped by `from` (compressed rows).
struct HalfEdges {
  std::vector<int32_t> begin;                     // vertices + 1 offsets
  std::vector<std::pair<int32_t, int32_t>> out;  // (to, apex)
  HalfEdges(const std::vector<std::array<int32_t, 3>>& triangles, std::size_t vertices) : begin(vertices + 1, 0) {
    for (const auto& t : triangles)
      for (int32_t c : t) ++begin[c + 1];
    for (std::size_t v = 0; v < vertices; ++v) begin[v + 1] += begin[v];
    std::vector<int32_t> fill(begin.begin(), begin.end() - 1);
    out.resize(3 * triangles.size());
    for (const auto& t : triangles)
      for (int i = 0; i < 3; ++i) out[fill[t[i]]++] = {t[(i + 1) % 3], t[(i + 2) % 3]};
  }
  int outDegree(int32_t from) const { return begin[from + 1] - begin[from]; }
  // The apex of the (first) triangle with from → to, or -1 when there is none.
  int32_t apex(int32_t from, int32_t to) const {
    for (int32_t i = begin[from]; i < begin[from + 1]; ++i)
      if (out[i].first == to) return out[i].second;
    return -1;
  }
};

const Icosphere& testSphere() { return *Icosphere::get(kTestLevel); }

TEST(Icosphere, CountsMatchTheTableAndTheLevelsAreNested) {
  EXPECT_EQ(Icosphere::vertexCount(0), 12u);
  EXPECT_EQ(Icosphere::vertexCount(7), 163842u);
  EXPECT_EQ(Icosphere::vertexCount(8), 655362u);
  EXPECT_EQ(Icosphere::vertexCount(10), 10485762u);
  const Icosphere& big = testSphere();
  for (int level = 0; level <= kTestLevel; ++level) {
    // Levels up to 6 are built afresh (and must equal the prefix of the shared level-8 sphere).
    const std::shared_ptr<const Icosphere> sphere =
        level <= 6 ? std::make_shared<const Icosphere>(level) : Icosphere::get(level);
    const Icosphere& s = *sphere;
    ASSERT_EQ(s.level(), level);
    ASSERT_EQ(s.vertices().size(), Icosphere::vertexCount(level));
    for (int j = 0; j <= level; ++j) {
      ASSERT_EQ(s.triangles(j).size(), 20u << (2 * j));
      ASSERT_EQ(s.triangles(j), big.triangles(j)) << "level " << j << " of sphere " << level;
      if (j < level) { ASSERT_EQ(s.stencils(j).size(), 30u << (2 * j)); }
    }
    // Same vertices, bit for bit, as the prefix of the level-8 sphere.
    for (std::size_t i = 0; i < s.vertices().size(); ++i) ASSERT_EQ(s.vertices()[i], big.vertices()[i]) << i;
  }
  EXPECT_EQ(Icosphere::get(3).get(), Icosphere::get(3).get());
}

TEST(Icosphere, BaseVerticesFollowTheDocumentedOrder) {
  const double phi = (1.0 + std::sqrt(5.0)) / 2.0;
  const auto& v = testSphere().vertices();
  const Eigen::Vector3d expected[12] = {{0, 1, phi},  {0, -1, phi},  {0, 1, -phi},  {0, -1, -phi},
                                        {1, phi, 0},  {-1, phi, 0},  {1, -phi, 0},  {-1, -phi, 0},
                                        {phi, 0, 1},  {phi, 0, -1},  {-phi, 0, 1},  {-phi, 0, -1}};
  for (int i = 0; i < 12; ++i) EXPECT_LT((v[i] - expected[i].normalized()).norm(), 1e-15) << i;
  // Level-0 triangles: smallest index first, lexicographic; level-0 edges: a < b, lexicographic.
  const auto& t0 = testSphere().triangles(0);
  EXPECT_TRUE(std::is_sorted(t0.begin(), t0.end()));
  for (const auto& t : t0) EXPECT_TRUE(t[0] < t[1] && t[0] < t[2]);
  EXPECT_EQ(t0[0], (std::array<int32_t, 3>{0, 1, 8}));
  const auto e0 = testSphere().stencils(0);
  for (std::size_t k = 0; k < e0.size(); ++k) {
    EXPECT_LT(e0[k].v0, e0[k].v1);
    if (k > 0) { EXPECT_LT(std::make_pair(e0[k - 1].v0, e0[k - 1].v1), std::make_pair(e0[k].v0, e0[k].v1)); }
  }
  EXPECT_EQ(e0[0].v0, 0);
  EXPECT_EQ(e0[0].v1, 1);
}

TEST(Icosphere, EveryLevelIsAClosedCounterClockwiseTriangulation) {
  const Icosphere& s = testSphere();
  const auto& v = s.vertices();
  for (const auto& x : v) ASSERT_NEAR(x.norm(), 1.0, 1e-15);
  for (int j = 0; j <= kTestLevel; ++j) {
    const auto& tri = s.triangles(j);
    const std::size_t vj = Icosphere::vertexCount(j);
    std::vector<int> valence(vj, 0);
    for (const auto& t : tri) {
      for (int32_t c : t) ASSERT_TRUE(c >= 0 && static_cast<std::size_t>(c) < vj);
      ASSERT_GT(v[t[0]].dot(v[t[1]].cross(v[t[2]])), 0.0);  // CCW seen from outside
    }
    const HalfEdges half(tri, vj);
    // Each directed half-edge occurs once and its reverse once: every edge lies in exactly two
    // triangles, with opposite orientations.
    std::size_t half_edges = 0;
    for (std::size_t from = 0; from < vj; ++from) {
      const int32_t f = static_cast<int32_t>(from);
      for (int32_t i = half.begin[f]; i < half.begin[f + 1]; ++i) {
        const int32_t to = half.out[i].first;
        for (int32_t k = half.begin[f]; k < i; ++k) ASSERT_NE(half.out[k].first, to) << "repeated " << from << "→" << to;
        ASSERT_GE(half.apex(to, f), 0) << "no " << to << "→" << from;
        ++half_edges;
      }
      valence[from] = half.outDegree(f);
    }
    const std::size_t edges = half_edges / 2;
    EXPECT_EQ(half_edges % 2, 0u);
    EXPECT_EQ(edges, 30u << (2 * j));
    EXPECT_EQ(static_cast<long>(vj) - static_cast<long>(edges) + static_cast<long>(tri.size()), 2);
    for (std::size_t i = 0; i < vj; ++i) ASSERT_EQ(valence[i], i < 12 ? 5 : 6) << "vertex " << i << " level " << j;
  }
}

TEST(Icosphere, StencilsNameTheButterflyNeighbours) {
  const Icosphere& s = testSphere();
  const auto& v = s.vertices();
  for (int j = 0; j < kTestLevel; ++j) {
    const std::size_t vj = Icosphere::vertexCount(j);
    const HalfEdges half(s.triangles(j), vj);
    const auto st = s.stencils(j);
    for (std::size_t k = 0; k < st.size(); ++k) {
      const OddVertexStencil& e = st[k];
      std::array<int32_t, 8> all = {e.v0, e.v1, e.f0, e.f1, e.w[0], e.w[1], e.w[2], e.w[3]};
      std::sort(all.begin(), all.end());
      ASSERT_EQ(std::adjacent_find(all.begin(), all.end()), all.end()) << "level " << j << " edge " << k;
      for (int32_t i : all) ASSERT_TRUE(i >= 0 && static_cast<std::size_t>(i) < vj);
      ASSERT_LT((v[vj + k] - (v[e.v0] + v[e.v1]).normalized()).norm(), 1e-15);
      ASSERT_EQ(half.apex(e.v0, e.v1), e.f0);
      ASSERT_EQ(half.apex(e.v1, e.v0), e.f1);
      // Across (v0,f0) from (v0,v1,f0), which holds f0 → v0, the other triangle holds v0 → f0.
      ASSERT_EQ(half.apex(e.v0, e.f0), e.w[0]);
      ASSERT_EQ(half.apex(e.f0, e.v1), e.w[1]);
      ASSERT_EQ(half.apex(e.f1, e.v0), e.w[2]);
      ASSERT_EQ(half.apex(e.v1, e.f1), e.w[3]);
    }
  }
}

TEST(Icosphere, EdgesAndTrianglesFollowTheDocumentedChildOrder) {
  const Icosphere& s = testSphere();
  for (int j = 0; j + 1 < kTestLevel; ++j) {
    const int32_t vj = static_cast<int32_t>(Icosphere::vertexCount(j));
    const auto st = s.stencils(j);
    const auto fine = s.stencils(j + 1);
    // The odd vertex of level-j edge {p, q}: from a sorted list of (pair, odd vertex).
    std::vector<std::pair<std::pair<int32_t, int32_t>, int32_t>> mids;
    for (std::size_t k = 0; k < st.size(); ++k)
      mids.push_back({{std::min(st[k].v0, st[k].v1), std::max(st[k].v0, st[k].v1)}, vj + static_cast<int32_t>(k)});
    std::sort(mids.begin(), mids.end());
    auto mid = [&](int32_t p, int32_t q) {
      const auto key = std::make_pair(std::min(p, q), std::max(p, q));
      const auto it = std::lower_bound(mids.begin(), mids.end(), std::make_pair(key, int32_t(-1)));
      return it != mids.end() && it->first == key ? it->second : -1;
    };
    for (std::size_t k = 0; k < st.size(); ++k) {
      const OddVertexStencil& e = st[k];
      const int32_t m = vj + static_cast<int32_t>(k);
      const std::pair<int32_t, int32_t> expected[4] = {
          {e.v0, m}, {m, e.v1}, {mid(e.v1, e.f0), mid(e.f0, e.v0)}, {mid(e.v0, e.f1), mid(e.v1, e.f1)}};
      for (int c = 0; c < 4; ++c) {
        ASSERT_EQ(fine[4 * k + c].v0, expected[c].first) << "level " << j << " edge " << k << " child " << c;
        ASSERT_EQ(fine[4 * k + c].v1, expected[c].second) << "level " << j << " edge " << k << " child " << c;
      }
    }
    const auto& coarse_tri = s.triangles(j);
    const auto& fine_tri = s.triangles(j + 1);
    for (std::size_t t = 0; t < coarse_tri.size(); ++t) {
      const auto& p = coarse_tri[t];
      const int32_t m01 = mid(p[0], p[1]), m12 = mid(p[1], p[2]), m20 = mid(p[2], p[0]);
      ASSERT_EQ(fine_tri[4 * t + 0], (std::array<int32_t, 3>{p[0], m01, m20}));
      ASSERT_EQ(fine_tri[4 * t + 1], (std::array<int32_t, 3>{m01, p[1], m12}));
      ASSERT_EQ(fine_tri[4 * t + 2], (std::array<int32_t, 3>{m20, m12, p[2]}));
      ASSERT_EQ(fine_tri[4 * t + 3], (std::array<int32_t, 3>{m01, m12, m20}));
    }
  }
}

TEST(Icosphere, CoefficientTreeIsTheOneToFourEdgeTree) {
  for (int level = 0; level <= kTestLevel; ++level) {
    const std::shared_ptr<const Icosphere> s = Icosphere::get(level);
    const CoefficientTree tree = buildCoefficientTree(*s);
    const std::size_t count = Icosphere::vertexCount(level);
    ASSERT_EQ(tree.nodeCount(), count);
    ASSERT_EQ(tree.band.size(), count);
    ASSERT_EQ(tree.roots, (std::vector<int32_t>{0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11}));
    std::vector<int> parents(count, 0);
    int base_with_three = 0;
    for (int32_t v = 0; v < 12; ++v) {
      ASSERT_EQ(tree.band[v], 0);
      const int n = tree.childCount(v);
      if (level == 0) {
        ASSERT_EQ(n, 0);
        continue;
      }
      ASSERT_TRUE(n == 2 || n == 3) << "base vertex " << v << " has " << n;
      base_with_three += n == 3;
      for (int i = 0; i < n; ++i) {
        const int32_t child = tree.childrenOf(v)[i];
        ASSERT_TRUE(child >= 12 && child < 42);
        const OddVertexStencil& e = s->stencils(0)[child - 12];
        ASSERT_TRUE(e.v0 == v || e.v1 == v);  // an incident edge
        if (i > 0) { ASSERT_LT(tree.childrenOf(v)[i - 1], child); }
      }
    }
    if (level > 0) { EXPECT_EQ(base_with_three, 6); }
    for (int j = 0; j < level; ++j) {
      const std::size_t vj = Icosphere::vertexCount(j), vj1 = Icosphere::vertexCount(j + 1);
      const bool has_children = j + 2 <= level;
      for (std::size_t k = 0; k < vj1 - vj; ++k) {
        const int32_t node = static_cast<int32_t>(vj + k);
        ASSERT_EQ(tree.band[node], j + 1);
        ASSERT_EQ(tree.childCount(node), has_children ? 4 : 0);
        for (int c = 0; c < tree.childCount(node); ++c)
          ASSERT_EQ(tree.childrenOf(node)[c], static_cast<int32_t>(vj1 + 4 * k + c));
      }
    }
    for (std::size_t node = 0; node < count; ++node)
      for (int c = 0; c < tree.childCount(static_cast<int32_t>(node)); ++c) {
        const int32_t child = tree.childrenOf(static_cast<int32_t>(node))[c];
        ASSERT_GT(child, static_cast<int32_t>(node));  // parents precede children
        ++parents[child];
      }
    for (std::size_t node = 0; node < count; ++node) ASSERT_EQ(parents[node], node < 12 ? 0 : 1) << node;
    // Subtree sizes, bottom-up (children have larger indices).
    std::vector<int64_t> size(count, 1);
    for (std::size_t node = count; node-- > 0;)
      for (int c = 0; c < tree.childCount(static_cast<int32_t>(node)); ++c)
        size[node] += size[tree.childrenOf(static_cast<int32_t>(node))[c]];
    int64_t total = 0;
    for (int32_t r : tree.roots) total += size[r];
    EXPECT_EQ(total, static_cast<int64_t>(count));
  }
}

TEST(Icosphere, IsIdenticalForOneAndTwoThreads) {
  const int saved = omp_get_max_threads();
  omp_set_num_threads(1);
  const Icosphere one(7);
  omp_set_num_threads(2);
  const Icosphere two(7);
  omp_set_num_threads(saved);
  ASSERT_EQ(one.vertices(), two.vertices());
  for (int j = 0; j <= 7; ++j) ASSERT_EQ(one.triangles(j), two.triangles(j));
  for (int j = 0; j < 7; ++j)
    ASSERT_EQ(0, std::memcmp(one.stencils(j).data(), two.stencils(j).data(), one.stencils(j).size_bytes()));
}

// Level 10 (10.5M vertices) is built and checked, with its wavelet tables, by
// SphericalWavelet.LevelTenIcosphereAndTablesBuild (one build of 1.4 GB serves both).

}  // namespace
}  // namespace surfelwave
