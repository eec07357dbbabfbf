#include <gtest/gtest.h>

#include "surfelwave/generate.h"
#include "surfelwave/prep.h"

namespace surfelwave {
namespace {

Mesh generated(const std::string& shape) {
  Result<Mesh> mesh = generateMesh(shape, 24);
  EXPECT_TRUE(mesh.ok());
  return mesh.ok() ? *mesh : Mesh{};
}

TEST(MeshTopology, ClosedShapesHaveTheirGenus) {
  const MeshTopology sphere = meshTopology(generated("sphere"));
  EXPECT_EQ(sphere.components, 1u);
  EXPECT_EQ(sphere.boundary_loops, 0u);
  EXPECT_EQ(sphere.euler, 2);
  EXPECT_EQ(sphere.genus, 0);
  const MeshTopology torus = meshTopology(generated("torus"));
  EXPECT_EQ(torus.euler, 0);
  EXPECT_EQ(torus.genus, 1);
  EXPECT_EQ(describeTopology(torus), "genus 1, Euler characteristic 0, 0 boundary loops, 1 component");
  const MeshTopology two = meshTopology(generated("two-spheres"));
  EXPECT_EQ(two.components, 2u);
  EXPECT_EQ(two.euler, 4);
  EXPECT_EQ(two.genus, -1);
}

TEST(MeshTopology, HolesAreBoundaryLoopsAndKeepGenusZero) {
  Mesh mesh = generated("sphere");
  // Two holes: drop every triangle with a vertex near either pole, and one unreferenced vertex stays.
  std::vector<std::array<uint32_t, 3>> kept;
  for (const auto& t : mesh.triangles) {
    bool polar = false;
    for (uint32_t v : t) polar |= std::abs(mesh.vertices.position[v].z()) > 0.9;
    if (!polar) kept.push_back(t);
  }
  mesh.triangles = kept;
  const MeshTopology open = meshTopology(mesh);
  EXPECT_EQ(open.components, 1u);
  EXPECT_EQ(open.boundary_loops, 2u);
  EXPECT_EQ(open.euler, 0);  // an annulus
  EXPECT_EQ(open.genus, 0);
  EXPECT_GT(open.boundary_edges, 0u);
}

TEST(MeshTopology, AnEdgeWithThreeFacesIsNonManifold) {
  Mesh mesh;
  mesh.vertices.position = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}};
  mesh.triangles = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};
  const MeshTopology t = meshTopology(mesh);
  EXPECT_EQ(t.non_manifold_edges, 1u);
  EXPECT_EQ(t.genus, -1);
  EXPECT_NE(describeTopology(t).find("1 non-manifold edges"), std::string::npos);
}

}  // namespace
}  // namespace surfelwave
