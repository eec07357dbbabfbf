// The topology of a surfel set that has no faces (beyond the paper): the evidence behind "this is
// not one genus-0 surface" for point input, as meshTopology gives it for meshes.
// Each surfel's graph neighbours, projected onto its tangent plane, give its Voronoi cell there
// (a square of twice the farthest neighbour's distance clipped by the bisectors) and so its
// Delaunay star: the triangles (i, a, b) of consecutive cell edges a, b. A triangle is kept when
// all three corners' stars hold it (the local Delaunay triangulation of Gopi, Krishnan and Silva
// 2000, with agreement in place of their merging). Each star is a fan, so no edge carries more
// than two kept triangles; a surfel whose kept triangles form several fans (where a neighbour
// disagreed) becomes one vertex per fan. The result is a manifold, perhaps with holes where the
// stars disagree, and holes do not change the genus: g = (2 − χ − b) / 2 on its largest piece.
// Four co-circular neighbours (regular grids) leave a cell edge of zero length; all four corners
// then pick the quad's diagonal holding the lowest index, so that their stars agree.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <string>

#include <omp.h>

#include "surfelwave/mapping.h"
#include "util/disjoint_sets.h"

namespace surfelwave {
namespace {

constexpr double kTouch = 1e-9;      // × the cell's half-size: a bisector this close to a corner cuts it
constexpr double kShortEdge = 1e-6;  // × the cell's half-size: a cell edge this short is a co-circular tie

struct CellEdge {
  Eigen::Vector2d start;  // the edge runs from here to the next edge's start, counter-clockwise
  int64_t neighbour;      // the neighbour whose bisector it lies on; −1: the bounding square
};

// Clips the convex cell `cell` by {x : a·x <= c − slack}, the bisector of `neighbour`, into `out`.
// The slack makes a bisector that only touches a corner (a co-circular neighbour) cut it, leaving
// an edge of about zero length, whatever the rounding.
void clipCell(const std::vector<CellEdge>& cell, const Eigen::Vector2d& a, double c, double slack, int64_t neighbour,
              std::vector<CellEdge>& out) {
  out.clear();
  const std::size_t m = cell.size();
  for (std::size_t k = 0; k < m; ++k) {
    const CellEdge& p = cell[k];
    const Eigen::Vector2d& q = cell[(k + 1) % m].start;
    const double sp = a.dot(p.start) - c, sq = a.dot(q) - c;
    const bool p_in = sp <= -slack, q_in = sq <= -slack;
    if (p_in) out.push_back(p);
    if (p_in != q_in) {
      const double t = std::clamp(sp / (sp - sq), 0.0, 1.0);  // sp = sq = 0 is not possible: one of them is in
      out.push_back({p.start + t * (q - p.start), p_in ? neighbour : p.neighbour});
    }
  }
}

using Triangle = std::array<uint32_t, 3>;

Triangle sorted(uint32_t a, uint32_t b, uint32_t c) {
  Triangle t{a, b, c};
  std::sort(t.begin(), t.end());
  return t;
}

// The triangles of surfel i's Delaunay star, appended to `star` with sorted corners.
void delaunayStar(const SurfelSet& surfels, const SurfelGraph& graph, uint32_t i, std::vector<CellEdge>& cell,
                  std::vector<CellEdge>& scratch, std::vector<std::pair<double, uint32_t>>& order,
                  std::vector<Triangle>& star) {
  const Eigen::Vector3d& n = surfels.normal[i];
  const Eigen::Vector3d t1 = n.unitOrthogonal(), t2 = n.cross(t1);
  order.clear();
  for (uint32_t j : graph.neighbours(i)) {
    if (j == i || !(surfels.normal[j].dot(n) > 0.0)) continue;
    const Eigen::Vector3d d = surfels.position[j] - surfels.position[i];
    const double r2 = d.dot(t1) * d.dot(t1) + d.dot(t2) * d.dot(t2);
    if (r2 > 0.0) order.emplace_back(r2, j);
  }
  if (order.size() < 2) return;
  std::sort(order.begin(), order.end());  // near neighbours first: they cut the cell down soonest
  const double half = 2.0 * std::sqrt(order.back().first);
  cell = {{{-half, -half}, -1}, {{half, -half}, -1}, {{half, half}, -1}, {{-half, half}, -1}};
  double cell_radius = std::sqrt(2.0) * half;  // of the cell's farthest corner
  for (const auto& [r2, j] : order) {
    // Farther neighbours' bisectors pass outside the cell, with the slack to spare: the cell is final.
    if (0.5 * std::sqrt(r2) >= cell_radius + kTouch * half) break;
    const Eigen::Vector3d d = surfels.position[j] - surfels.position[i];
    const Eigen::Vector2d q(d.dot(t1), d.dot(t2));
    clipCell(cell, q, 0.5 * r2, kTouch * std::sqrt(r2) * half, j, scratch);
    std::swap(cell, scratch);
    double farthest2 = 0.0;
    for (const CellEdge& e : cell) farthest2 = std::max(farthest2, e.start.squaredNorm());
    cell_radius = std::sqrt(farthest2);
  }
  const std::size_t m = cell.size();
  if (m < 3) return;
  // An edge of (near) zero length: its neighbour d and the edges' a and b before and after are
  // co-circular with i; d stays (diagonal i–d) only if that diagonal holds the quad's lowest index.
  const double tiny = kShortEdge * half;
  std::array<bool, 256> dropped{};
  if (m > dropped.size()) return;  // a cell of more than 256 edges: no star (cannot happen for a real neighbourhood)
  for (std::size_t k = 0; k < m; ++k) {
    const int64_t a = cell[(k + m - 1) % m].neighbour, d = cell[k].neighbour, b = cell[(k + 1) % m].neighbour;
    if (d < 0 || a < 0 || b < 0 || (cell[(k + 1) % m].start - cell[k].start).norm() >= tiny) continue;
    dropped[k] = std::min<int64_t>(i, d) > std::min(a, b);
  }
  std::array<int64_t, 256> ring{};
  std::size_t r = 0;
  for (std::size_t k = 0; k < m; ++k)
    if (!dropped[k]) ring[r++] = cell[k].neighbour;
  for (std::size_t k = 0; k < r; ++k) {
    const int64_t a = ring[k], b = ring[(k + 1) % r];
    if (a >= 0 && b >= 0 && a != b) star.push_back(sorted(i, uint32_t(a), uint32_t(b)));
  }
}

}  // namespace

SurfelTopology surfelTopology(const SurfelSet& surfels, const SurfelGraph& graph) {
  SurfelTopology out;
  const std::size_t n = surfels.size();
  if (n == 0 || graph.vertexCount() != n || !surfels.hasNormals()) return out;
  // The stars, in surfel order whatever the thread count (static schedule: thread t holds the t-th
  // run of surfels).
  std::vector<std::vector<Triangle>> stars;
#pragma omp parallel
  {
#pragma omp single
    stars.resize(std::size_t(omp_get_num_threads()));
    std::vector<Triangle>& star = stars[std::size_t(omp_get_thread_num())];
    std::vector<CellEdge> cell, scratch;
    std::vector<std::pair<double, uint32_t>> order;
#pragma omp for schedule(static)
    for (std::ptrdiff_t i = 0; i < std::ptrdiff_t(n); ++i)
      delaunayStar(surfels, graph, uint32_t(i), cell, scratch, order, star);
  }
  std::vector<Triangle> proposed;
  for (std::vector<Triangle>& star : stars) proposed.insert(proposed.end(), star.begin(), star.end());
  stars = {};
  std::sort(proposed.begin(), proposed.end());
  std::vector<Triangle> kept;
  for (std::size_t k = 0; k + 2 < proposed.size();) {
    std::size_t run = 1;
    while (k + run < proposed.size() && proposed[k + run] == proposed[k]) ++run;
    if (run == 3) kept.push_back(proposed[k]);  // a star holds a triangle once: three votes are its three corners
    k += run;
  }
  out.triangles = kept.size();

  // One vertex per fan: the kept triangles around a surfel, joined where they share an edge.
  std::vector<uint32_t> first(n + 1, 0);
  for (const Triangle& t : kept)
    for (uint32_t v : t) ++first[v + 1];
  std::partial_sum(first.begin(), first.end(), first.begin());
  std::vector<uint32_t> incident(3 * kept.size());
  {
    std::vector<uint32_t> fill(first.begin(), first.end() - 1);
    for (std::size_t t = 0; t < kept.size(); ++t)
      for (uint32_t v : kept[t]) incident[fill[v]++] = uint32_t(t);
  }
  std::vector<uint32_t> corner(3 * kept.size());  // new vertex of corner k of triangle t: corner[3t + k]
  uint32_t vertices = 0;
  std::vector<uint32_t> fan;
  for (uint32_t v = 0; v < n; ++v) {
    const uint32_t begin = first[v], count = first[v + 1] - begin;
    if (count == 0) continue;
    DisjointSets fans(count);
    for (uint32_t a = 0; a < count; ++a)
      for (uint32_t b = a + 1; b < count; ++b) {
        const Triangle &ta = kept[incident[begin + a]], &tb = kept[incident[begin + b]];
        int shared = 0;
        for (uint32_t x : ta) shared += x != v && (x == tb[0] || x == tb[1] || x == tb[2]);
        if (shared > 0) fans.join(a, b);
      }
    fan.assign(count, UINT32_MAX);
    uint32_t fans_here = 0;
    for (uint32_t a = 0; a < count; ++a) {
      const uint32_t root = fans.find(a);
      if (fan[root] == UINT32_MAX) fan[root] = vertices + fans_here++;
      const uint32_t t = incident[begin + a];
      const Triangle& tri = kept[t];
      corner[3 * t + uint32_t(tri[1] == v) + 2 * uint32_t(tri[2] == v)] = fan[root];
    }
    vertices += fans_here;
    out.split_surfels += fans_here > 1;
  }

  // The pieces (triangles joined by vertices); the topology of the largest.
  DisjointSets pieces(vertices);
  for (std::size_t t = 0; t < kept.size(); ++t) {
    pieces.join(corner[3 * t], corner[3 * t + 1]);
    pieces.join(corner[3 * t], corner[3 * t + 2]);
  }
  std::vector<std::size_t> piece_triangles(vertices, 0);
  for (std::size_t t = 0; t < kept.size(); ++t) ++piece_triangles[pieces.find(corner[3 * t])];
  uint32_t largest = 0;
  for (uint32_t v = 0; v < vertices; ++v) {
    out.pieces += pieces.find(v) == v;
    if (piece_triangles[v] > piece_triangles[largest]) largest = v;
  }
  Mesh piece;
  piece.vertices.position.resize(vertices);
  std::vector<uint8_t> in_piece(n, 0);
  for (std::size_t t = 0; t < kept.size(); ++t)
    if (pieces.find(corner[3 * t]) == largest) {
      piece.triangles.push_back({corner[3 * t], corner[3 * t + 1], corner[3 * t + 2]});
      for (uint32_t v : kept[t]) in_piece[v] = 1;
    }
  out.largest_piece = meshTopology(piece);
  out.coverage = double(std::count(in_piece.begin(), in_piece.end(), uint8_t(1))) / double(n);
  return out;
}

std::string describeSurfelTopology(const SurfelTopology& t) {
  const MeshTopology& m = t.largest_piece;
  char coverage[32];
  std::snprintf(coverage, sizeof coverage, "%.1f %%", 100.0 * t.coverage);
  if (!t.trusted())
    return std::string("no genus that can be trusted: a local triangulation holds only ") + coverage +
           " of the surfels in one piece";
  std::string s = "genus " + std::to_string(m.genus) + " (" + describeEulerAndBoundary(m) + ") on a local triangulation of " +
                  coverage + " of the surfels";
  if (t.pieces > 1) s += " (its largest of " + std::to_string(t.pieces) + " pieces)";
  return s;
}

}  // namespace surfelwave
