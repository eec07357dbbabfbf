// Topology of a triangle mesh from its faces alone: the counts behind "is this one genus-0
// surface?", which the codec needs (a sphere, possibly with holes).
#include <algorithm>
#include <unordered_map>

#include "surfelwave/prep.h"
#include "util/disjoint_sets.h"

namespace surfelwave {

MeshTopology meshTopology(const Mesh& mesh) {
  MeshTopology t;
  const std::size_t n = mesh.vertices.size();
  std::vector<uint8_t> used(n, 0);
  std::unordered_map<uint64_t, uint32_t> edge_faces;  // undirected edge → faces on it
  edge_faces.reserve(3 * mesh.triangles.size());
  DisjointSets pieces(n), loops(n);
  for (const auto& tri : mesh.triangles)
    for (int k = 0; k < 3; ++k) {
      const uint32_t a = tri[std::size_t(k)], b = tri[std::size_t((k + 1) % 3)];
      used[a] = 1;
      pieces.join(a, b);
      ++edge_faces[uint64_t(std::min(a, b)) << 32 | std::max(a, b)];
    }
  std::vector<uint8_t> on_boundary(n, 0);
  for (const auto& [key, faces] : edge_faces) {
    if (faces == 1) {
      const auto a = uint32_t(key >> 32), b = uint32_t(key & 0xFFFFFFFFu);
      ++t.boundary_edges;
      loops.join(a, b);
      on_boundary[a] = on_boundary[b] = 1;
    } else if (faces > 2) {
      ++t.non_manifold_edges;
    }
  }
  std::size_t vertices = 0;
  for (uint32_t v = 0; v < n; ++v) {
    if (!used[v]) continue;
    ++vertices;
    if (pieces.find(v) == v) ++t.components;
    if (on_boundary[v] && loops.find(v) == v) ++t.boundary_loops;
  }
  t.euler = std::ptrdiff_t(vertices) - std::ptrdiff_t(edge_faces.size()) + std::ptrdiff_t(mesh.triangles.size());
  if (t.components == 1 && t.non_manifold_edges == 0) t.genus = int((2 - std::ptrdiff_t(t.boundary_loops) - t.euler) / 2);
  return t;
}

std::string describeEulerAndBoundary(const MeshTopology& t) {
  return "Euler characteristic " + std::to_string(t.euler) + ", " + std::to_string(t.boundary_loops) + " boundary loop" +
         (t.boundary_loops == 1 ? "" : "s");
}

std::string describeTopology(const MeshTopology& t) {
  std::string s;
  if (t.genus >= 0) s = "genus " + std::to_string(t.genus) + ", ";
  s += describeEulerAndBoundary(t) + ", " + std::to_string(t.components) + " component" + (t.components == 1 ? "" : "s");
  if (t.non_manifold_edges > 0) s += ", " + std::to_string(t.non_manifold_edges) + " non-manifold edges";
  return s;
}

}  // namespace surfelwave
