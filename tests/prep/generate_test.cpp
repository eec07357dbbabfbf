#include <gtest/gtest.h>

#include <map>
#include <utility>

#include "surfelwave/generate.h"

namespace surfelwave {
namespace {

// Euler characteristic V - E + F of the referenced mesh, and whether every edge has two faces
// of opposite direction (closed and consistently oriented).
std::pair<long, bool> eulerAndOriented(const Mesh& mesh) {
  std::map<std::pair<uint32_t, uint32_t>, int> directed;
  for (const auto& t : mesh.triangles)
    for (int k = 0; k < 3; ++k) directed[{t[k], t[(k + 1) % 3]}]++;
  bool oriented = true;
  long undirected = 0;
  for (const auto& [edge, count] : directed) {
    if (count != 1 || !directed.count({edge.second, edge.first})) oriented = false;
    if (edge.first < edge.second) ++undirected;
  }
  return {static_cast<long>(mesh.vertices.size()) - undirected + static_cast<long>(mesh.triangles.size()), oriented};
}

double signedVolume(const Mesh& mesh) {
  double v = 0;
  for (const auto& t : mesh.triangles)
    v += mesh.vertices.position[t[0]].dot(mesh.vertices.position[t[1]].cross(mesh.vertices.position[t[2]])) / 6;
  return v;
}

TEST(Generate, SphereIsClosedOutwardGenusZeroOnTheUnitSphere) {
  Result<Mesh> mesh = generateMesh("sphere", 32);
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  for (const auto& p : mesh->vertices.position) EXPECT_NEAR(p.norm(), 1.0, 1e-15);
  auto [chi, oriented] = eulerAndOriented(*mesh);
  EXPECT_EQ(chi, 2);
  EXPECT_TRUE(oriented);
  EXPECT_GT(signedVolume(*mesh), 0.98 * 4.0 / 3.0 * M_PI);
  EXPECT_LT(signedVolume(*mesh), 4.0 / 3.0 * M_PI);
  EXPECT_EQ(mesh->vertices.color.size(), mesh->vertices.size());
}

TEST(Generate, TopologyOfEveryShape) {
  const std::map<std::string, long> euler = {{"sphere", 2}, {"ellipsoid", 2}, {"blob", 2}, {"torus", 0}, {"two-spheres", 4}};
  for (const std::string& name : generatedShapeNames()) {
    Result<Mesh> mesh = generateMesh(name, 24);
    ASSERT_TRUE(mesh.ok()) << name;
    auto [chi, oriented] = eulerAndOriented(*mesh);
    EXPECT_EQ(chi, euler.at(name)) << name;
    EXPECT_TRUE(oriented) << name;
    EXPECT_GT(signedVolume(*mesh), 0.0) << name;
  }
}

TEST(Generate, RejectsUnknownShapeAndBadResolution) {
  Result<Mesh> unknown = generateMesh("teapot", 32);
  ASSERT_FALSE(unknown.ok());
  EXPECT_EQ(unknown.status().code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(unknown.status().message().find("teapot"), std::string::npos);
  EXPECT_FALSE(generateMesh("sphere", 2).ok());
}

}  // namespace
}  // namespace surfelwave
