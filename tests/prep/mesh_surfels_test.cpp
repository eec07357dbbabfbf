#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "surfelwave/prep.h"

namespace surfelwave {
namespace {

// The 20-face icosahedron on the unit sphere, faces counter-clockwise seen from outside.
Mesh icosahedron() {
  const double phi = (1.0 + std::sqrt(5.0)) / 2.0;
  Mesh mesh;
  auto& x = mesh.vertices.position;
  for (double a : {-1.0, 1.0})
    for (double b : {-phi, phi}) {
      x.push_back(Eigen::Vector3d(0, a, b).normalized());
      x.push_back(Eigen::Vector3d(a, b, 0).normalized());
      x.push_back(Eigen::Vector3d(b, 0, a).normalized());
    }
  const double edge2 = 4.0 / (1.0 + phi * phi);  // (2 / |(0,1,phi)|)^2
  auto adjacent = [&](uint32_t i, uint32_t j) { return std::abs((x[i] - x[j]).squaredNorm() - edge2) < 1e-9; };
  for (uint32_t i = 0; i < 12; ++i)
    for (uint32_t j = i + 1; j < 12; ++j)
      for (uint32_t k = j + 1; k < 12; ++k)
        if (adjacent(i, j) && adjacent(j, k) && adjacent(i, k)) {
          const bool outward = (x[j] - x[i]).cross(x[k] - x[i]).dot(x[i] + x[j] + x[k]) > 0;
          mesh.triangles.push_back(outward ? std::array<uint32_t, 3>{i, j, k} : std::array<uint32_t, 3>{i, k, j});
        }
  return mesh;
}

TEST(MeshSurfels, IcosahedronNormalsRadiiAndOrder) {
  const Mesh mesh = icosahedron();
  ASSERT_EQ(mesh.triangles.size(), 20u);
  ReadReport report;
  Result<SurfelSet> s = meshToSurfels(mesh, &report);
  ASSERT_TRUE(s.ok()) << s.status().toString();
  ASSERT_EQ(s->size(), 12u);
  EXPECT_EQ(report.unreferenced_dropped, 0u);
  ASSERT_TRUE(s->consistent());
  EXPECT_FALSE(s->hasColors());
  const double edge = 4.0 / std::sqrt(10.0 + 2.0 * std::sqrt(5.0));  // unit circumradius
  for (std::size_t i = 0; i < 12; ++i) {
    EXPECT_EQ(s->position[i], mesh.vertices.position[i]);
    EXPECT_LT((s->normal[i] - mesh.vertices.position[i]).norm(), 1e-12) << i;
    EXPECT_NEAR(s->radius[i], edge / std::sqrt(3.0), 1e-12);
  }
}

TEST(MeshSurfels, RadiusIsLongestIncidentEdgeOverSqrt3) {
  Mesh mesh = icosahedron();
  for (Eigen::Vector3d& p : mesh.vertices.position) p = Eigen::Vector3d(p.x() * 1.3, p.y() * 0.8, p.z() * 2.1);
  Result<SurfelSet> s = meshToSurfels(mesh);
  ASSERT_TRUE(s.ok());
  std::vector<double> longest(12, 0.0);
  for (const auto& t : mesh.triangles)
    for (int k = 0; k < 3; ++k) {
      const double e = (mesh.vertices.position[t[k]] - mesh.vertices.position[t[(k + 1) % 3]]).norm();
      longest[t[k]] = std::max(longest[t[k]], e);
      longest[t[(k + 1) % 3]] = std::max(longest[t[(k + 1) % 3]], e);
    }
  for (std::size_t i = 0; i < 12; ++i) EXPECT_EQ(s->radius[i], longest[i] / std::sqrt(3.0)) << i;
  // Area-weighted normal: the normalised sum of the unnormalised face cross products.
  std::vector<Eigen::Vector3d> sum(12, Eigen::Vector3d::Zero());
  for (const auto& t : mesh.triangles) {
    const auto& x = mesh.vertices.position;
    const Eigen::Vector3d c = (x[t[1]] - x[t[0]]).cross(x[t[2]] - x[t[0]]);
    for (uint32_t v : t) sum[v] += c;
  }
  for (std::size_t i = 0; i < 12; ++i) EXPECT_LT((s->normal[i] - sum[i].normalized()).norm(), 1e-14);
}

TEST(MeshSurfels, UnreferencedVerticesAreDroppedAndCounted) {
  Mesh mesh = icosahedron();
  // A stray vertex in front, one in the middle and one at the end; shift the faces to match.
  auto& x = mesh.vertices.position;
  x.insert(x.begin(), Eigen::Vector3d(9, 9, 9));
  x.insert(x.begin() + 7, Eigen::Vector3d(-9, 9, 9));
  x.push_back(Eigen::Vector3d(9, -9, 9));
  for (auto& t : mesh.triangles)
    for (uint32_t& v : t) v = v < 6 ? v + 1 : v + 2;
  ExtraProperty id{"id", ScalarType::kInt32, {}};
  for (std::size_t i = 0; i < x.size(); ++i) id.values.push_back(static_cast<double>(i) * 10.0);
  mesh.vertices.setExtra(id);

  ReadReport report;
  Result<SurfelSet> s = meshToSurfels(mesh, &report);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(report.unreferenced_dropped, 3u);
  ASSERT_EQ(s->size(), 12u);
  ASSERT_TRUE(s->consistent());
  const Mesh plain = icosahedron();
  const ExtraProperty* carried = s->findExtra("id");
  ASSERT_NE(carried, nullptr);
  EXPECT_EQ(carried->type, ScalarType::kInt32);
  for (std::size_t i = 0; i < 12; ++i) {
    EXPECT_EQ(s->position[i], plain.vertices.position[i]);
    const std::size_t original = i < 6 ? i + 1 : i + 2;
    EXPECT_EQ(carried->values[i], static_cast<double>(original) * 10.0);
  }
}

TEST(MeshSurfels, CornerNormalsWhenPresent) {
  Mesh mesh = icosahedron();
  mesh.corner_normal_pool = {Eigen::Vector3d(0, 0, 2), Eigen::Vector3d(0, 3, 0), Eigen::Vector3d(1, 0, 0)};
  std::vector<Eigen::Vector3d> expected(12, Eigen::Vector3d::Zero());
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    std::array<uint32_t, 3> c;
    for (int k = 0; k < 3; ++k) {
      c[k] = static_cast<uint32_t>((t + 2 * k) % 3);
      expected[mesh.triangles[t][k]] += mesh.corner_normal_pool[c[k]];
    }
    mesh.corner_normal.push_back(c);
  }
  Result<SurfelSet> s = meshToSurfels(mesh);
  ASSERT_TRUE(s.ok());
  for (std::size_t i = 0; i < 12; ++i) {
    EXPECT_LT((s->normal[i] - expected[i].normalized()).norm(), 1e-15) << i;
    EXPECT_NEAR(s->normal[i].norm(), 1.0, 1e-15);
  }
}

TEST(MeshSurfels, TextureColourIsTheMeanOverCorners) {
  Mesh mesh = icosahedron();
  mesh.texture.width = 2;
  mesh.texture.height = 2;
  // Top row red, green; bottom row blue, (51, 102, 153).
  mesh.texture.rgb = {255, 0, 0, 0, 255, 0, 0, 0, 255, 51, 102, 153};
  mesh.uv = {{0.25, 0.25}, {0.75, 0.25}, {0.25, 0.75}, {0.75, 0.75}};  // pixel centres
  auto pixel = [&](const Eigen::Vector2d& uv) -> Eigen::Vector3d {
    const int px = uv.x() < 0.5 ? 0 : 1;
    const int py = uv.y() < 0.5 ? 1 : 0;  // v up: v < 0.5 is the bottom row
    const uint8_t* c = &mesh.texture.rgb[3 * (py * 2 + px)];
    return Eigen::Vector3d(c[0], c[1], c[2]) / 255.0;
  };
  std::vector<Eigen::Vector3d> sum(12, Eigen::Vector3d::Zero());
  std::vector<int> corners(12, 0);
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    std::array<uint32_t, 3> c;
    for (int k = 0; k < 3; ++k) {
      c[k] = static_cast<uint32_t>((3 * t + k) % 4);
      sum[mesh.triangles[t][k]] += pixel(mesh.uv[c[k]]);
      ++corners[mesh.triangles[t][k]];
    }
    mesh.corner_uv.push_back(c);
  }
  ASSERT_TRUE(mesh.hasTexture());
  Result<SurfelSet> s = meshToSurfels(mesh);
  ASSERT_TRUE(s.ok());
  ASSERT_TRUE(s->hasColors());
  for (std::size_t i = 0; i < 12; ++i) {
    EXPECT_EQ(corners[i], 5);
    const Eigen::Vector3d expected = sum[i] / corners[i];
    EXPECT_LT((s->color[i].cast<double>() - expected).norm(), 1e-6) << i;
  }

  // Vertex colours, when present, win over the texture.
  for (std::size_t i = 0; i < 12; ++i) mesh.vertices.color.push_back(Eigen::Vector3f(0.1f, 0.2f, float(i) / 12));
  Result<SurfelSet> v = meshToSurfels(mesh);
  ASSERT_TRUE(v.ok());
  for (std::size_t i = 0; i < 12; ++i) EXPECT_EQ(v->color[i], mesh.vertices.color[i]);
}

TEST(MeshSurfels, PointSetIsReturnedUnchanged) {
  Mesh mesh = icosahedron();
  mesh.triangles.clear();
  mesh.vertices.radius.assign(12, 0.5);
  Result<SurfelSet> s = meshToSurfels(mesh);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->position, mesh.vertices.position);
  EXPECT_EQ(s->radius, mesh.vertices.radius);
  EXPECT_FALSE(s->hasNormals());
}

TEST(MeshSurfels, BadIndicesAreReported) {
  Mesh mesh = icosahedron();
  mesh.triangles[4][1] = 12;
  Result<SurfelSet> s = meshToSurfels(mesh);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.status().code(), ErrorCode::kIndexOutOfRange);
  EXPECT_NE(s.status().message().find("triangle 4"), std::string::npos) << s.status().message();
}

}  // namespace
}  // namespace surfelwave
