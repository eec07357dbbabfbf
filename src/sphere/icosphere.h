// Internal: the icosahedral hierarchy on the unit sphere (ALGORITHMS.md §1.1), with the 8-point
// butterfly stencil of every odd vertex (§1.2) and the 1→4 coefficient tree of §2.1 (roots: option
// R1). Vertices are in the nested order of §1.1, so a V_j × C signal is a prefix of a V_J × C one.
//
// The order of vertices, edges and triangles is part of the file format; it is fixed as follows.
//  * Base vertices: index 4g + 2·[s2 < 0] + [s1 < 0] (g = 0, 1, 2; s1, s2 = ±1) is the normalised
//    cyclic shift by g of p = (0, s1, s2·φ), φ = (1+√5)/2: component i is p[(i + g) mod 3]. So
//    0..3 = (0, ±1, ±φ), 4..7 = (±1, ±φ, 0), 8..11 = (±φ, 0, ±1) (sign of 1 varying fastest).
//  * Level-0 triangles: the 20 triples of mutually adjacent base vertices, each written with its
//    smallest index first and counter-clockwise seen from outside, in lexicographic order.
//  * Level-0 edges: the 30 pairs {a, b} of adjacent base vertices, oriented a < b, in lexicographic
//    order of (a, b).
//  * An oriented edge (a, b) has on its left the triangle (a, b, c) in which a → b runs
//    counter-clockwise, and on its right the triangle (b, a, d).
//  * Level j → j+1: level-j edge k (a, b; triangles (a, b, c), (b, a, d)) gets the odd vertex
//    V_j + k = normalize(a + b) = m and owns the level-(j+1) edges 4k+0..4k+3, oriented as written:
//    (a, m), (m, b), (m_bc, m_ca), (m_ad, m_bd). (Every one of them has the central child triangle
//    of abc or abd on its left when it is interior.) Level-j triangle t = (p0, p1, p2) becomes the
//    level-(j+1) triangles 4t+0..4t+3: (p0, m01, m20), (m01, p1, m12), (m20, m12, p2), (m01, m12, m20).
//  * Tree roots: base vertex v's children are the level-0 coefficients V_0 + k of the level-0 edges
//    it owns; each edge starts owned by its lower end, then ownership is moved along directed
//    paths (breadth-first, lowest index first) until every base vertex owns 2 or 3 edges
//    (balanceBaseOwnership in icosphere.cpp documents the exact steps).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "coding/coefficient_tree.h"

namespace surfelwave {

// The butterfly stencil of one odd vertex created by splitting level-j edge (v0, v1); all indices
// are level-j vertices (< V_j).
struct OddVertexStencil {
  int32_t v0, v1;  // edge ends (the edge's orientation: v0 = a, v1 = b)
  int32_t f0, f1;  // apices of the two level-j triangles on the edge: (v0, v1, f0) and (v1, v0, f1)
  int32_t w[4];    // wings: far apices across (v0,f0), (v1,f0), (v0,f1), (v1,f1)
};

class Icosphere {
 public:
  static constexpr int kMaxLevel = 10;

  // Levels 0..level, 0 <= level <= kMaxLevel. Deterministic (same bits on every run).
  // Cost O(V_level) time; memory about 90 bytes per finest vertex (0.93 GB at level 10).
  explicit Icosphere(int level);

  // The shared hierarchy of `level`, built once on first use and kept for the life of the process.
  // Thread-safe (one mutex per level).
  static std::shared_ptr<const Icosphere> get(int level);

  // V_j = 10·4^j + 2, E_j = 30·4^j, F_j = 20·4^j.
  static std::size_t vertexCount(int j) { return 10 * (std::size_t(1) << (2 * j)) + 2; }
  static std::size_t edgeCount(int j) { return 30 * (std::size_t(1) << (2 * j)); }
  static std::size_t triangleCount(int j) { return 20 * (std::size_t(1) << (2 * j)); }

  int level() const { return level_; }
  // V_level unit vectors in nested order: the first V_j of them are the level-j vertices.
  const std::vector<Eigen::Vector3d>& vertices() const { return vertices_; }
  // Stencils of the odd vertices created at level j+1 (rows [V_j, V_{j+1}) in order), one per
  // level-j edge; 0 <= j < level. E_j entries.
  std::span<const OddVertexStencil> stencils(int j) const;
  // Triangles of level j (0 <= j <= level), counter-clockwise seen from outside, F_j entries of
  // indices into vertices() (< V_j).
  const std::vector<std::array<int32_t, 3>>& triangles(int j) const;
  // For each base vertex, the level-0 edges whose coefficient nodes are its tree children
  // (2 or 3 each, ascending); see the header comment.
  const std::array<std::vector<int32_t>, 12>& baseOwnership() const { return base_ownership_; }

 private:
  int level_;
  std::vector<Eigen::Vector3d> vertices_;
  std::vector<std::vector<OddVertexStencil>> stencils_;               // level_ entries
  std::vector<std::vector<std::array<int32_t, 3>>> triangles_;       // level_ + 1 entries
  std::array<std::vector<int32_t>, 12> base_ownership_;
};

// The 1→4 zerotree of ALGORITHMS.md §2.1 over all V_J coefficients of sphere (J = its level), in
// the nested row order of SphericalWavelet: roots are the 12 base vertices (band 0) with the
// level-0 coefficients of their owned edges as children; node V_j + k (band j+1) has the children
// V_{j+1} + 4k + c, c = 0..3, when V_{j+2} <= V_J, and is a leaf otherwise. Cost O(V_J).
CoefficientTree buildCoefficientTree(const Icosphere& sphere);

}  // namespace surfelwave
