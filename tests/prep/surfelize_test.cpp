#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <numbers>

#include "surfelwave/io.h"
#include "surfelwave/prep.h"
#include "util/knn.h"

namespace surfelwave {
namespace {

using Tri = std::array<uint32_t, 3>;

// Icosahedron subdivided `level` times, vertices on the unit sphere, faces counter-clockwise
// seen from outside.
Mesh icosphere(int level) {
  const double phi = (1.0 + std::sqrt(5.0)) / 2.0;
  Mesh mesh;
  auto& x = mesh.vertices.position;
  for (double a : {-1.0, 1.0})
    for (double b : {-phi, phi}) {
      x.push_back(Eigen::Vector3d(0, a, b).normalized());
      x.push_back(Eigen::Vector3d(a, b, 0).normalized());
      x.push_back(Eigen::Vector3d(b, 0, a).normalized());
    }
  const double edge2 = 4.0 / (1.0 + phi * phi);
  auto adjacent = [&](uint32_t i, uint32_t j) { return std::abs((x[i] - x[j]).squaredNorm() - edge2) < 1e-9; };
  for (uint32_t i = 0; i < 12; ++i)
    for (uint32_t j = i + 1; j < 12; ++j)
      for (uint32_t k = j + 1; k < 12; ++k)
        if (adjacent(i, j) && adjacent(j, k) && adjacent(i, k)) {
          const bool outward = (x[j] - x[i]).cross(x[k] - x[i]).dot(x[i] + x[j] + x[k]) > 0;
          mesh.triangles.push_back(outward ? Tri{i, j, k} : Tri{i, k, j});
        }
  for (int l = 0; l < level; ++l) {
    std::map<std::pair<uint32_t, uint32_t>, uint32_t> midpoint;
    auto mid = [&](uint32_t a, uint32_t b) {
      const auto key = std::minmax(a, b);
      auto [it, inserted] = midpoint.try_emplace(key, static_cast<uint32_t>(x.size()));
      if (inserted) x.push_back((x[a] + x[b]).normalized());
      return it->second;
    };
    std::vector<Tri> finer;
    for (const Tri& t : mesh.triangles) {
      const uint32_t ab = mid(t[0], t[1]), bc = mid(t[1], t[2]), ca = mid(t[2], t[0]);
      finer.insert(finer.end(), {Tri{t[0], ab, ca}, Tri{ab, t[1], bc}, Tri{ca, bc, t[2]}, Tri{ab, bc, ca}});
    }
    mesh.triangles = std::move(finer);
  }
  return mesh;
}

// The cube [-1, 1]^3, two triangles per face, counter-clockwise seen from outside.
Mesh cube() {
  Mesh mesh;
  for (int i = 0; i < 8; ++i)
    mesh.vertices.position.push_back(Eigen::Vector3d(i & 1 ? 1 : -1, i & 2 ? 1 : -1, i & 4 ? 1 : -1));
  const std::array<std::array<uint32_t, 4>, 6> quads = {
      {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}}};
  for (const auto& q : quads) {
    mesh.triangles.push_back({q[0], q[1], q[2]});
    mesh.triangles.push_back({q[0], q[2], q[3]});
  }
  return mesh;
}

// The unit square in z = 0 as an n×n grid of quads, uv = (x, y), normal +z.
Mesh planeGrid(int n) {
  Mesh mesh;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) {
      mesh.vertices.position.push_back(Eigen::Vector3d(double(i) / n, double(j) / n, 0.0));
      mesh.uv.push_back(Eigen::Vector2d(double(i) / n, double(j) / n));
    }
  auto at = [n](int i, int j) { return static_cast<uint32_t>(j * (n + 1) + i); };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      mesh.triangles.push_back({at(i, j), at(i + 1, j), at(i + 1, j + 1)});
      mesh.triangles.push_back({at(i, j), at(i + 1, j + 1), at(i, j + 1)});
    }
  mesh.corner_uv = mesh.triangles;
  return mesh;
}

// A texture whose red channel is u and green channel v (v up), blue constant.
Image gradientTexture(int w, int h) {
  Image image;
  image.width = w;
  image.height = h;
  image.rgb.resize(3 * w * h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      uint8_t* p = &image.rgb[3 * (y * w + x)];
      p[0] = static_cast<uint8_t>(std::lround(255.0 * (x + 0.5) / w));
      p[1] = static_cast<uint8_t>(std::lround(255.0 * (1.0 - (y + 0.5) / h)));
      p[2] = 77;
    }
  return image;
}

Eigen::Vector3d faceNormal(const Mesh& mesh, const Tri& t) {
  const auto& x = mesh.vertices.position;
  return (x[t[1]] - x[t[0]]).cross(x[t[2]] - x[t[0]]).normalized();
}

// The triangle that contains p within `tolerance` (plane distance and barycentrics), or -1.
int containingTriangle(const Mesh& mesh, const Eigen::Vector3d& p, double tolerance) {
  const auto& x = mesh.vertices.position;
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    const Tri& tri = mesh.triangles[t];
    const Eigen::Vector3d a = x[tri[0]], e1 = x[tri[1]] - a, e2 = x[tri[2]] - a;
    const Eigen::Vector3d n = e1.cross(e2);
    const double area2 = n.norm();
    if (std::abs(n.dot(p - a)) / area2 > tolerance) continue;
    const double b1 = n.dot((p - a).cross(e2)) / (area2 * area2);
    const double b2 = n.dot(e1.cross(p - a)) / (area2 * area2);
    const double slack = tolerance * 10;
    if (b1 >= -slack && b2 >= -slack && b1 + b2 <= 1 + slack) return static_cast<int>(t);
  }
  return -1;
}

std::vector<double> nearestDistances(const std::vector<Eigen::Vector3d>& points) {
  const PointKdTree tree(points);
  std::vector<double> d(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    uint32_t index[2];
    double dist2[2];
    tree.knn(points[i], 2, index, dist2);
    d[i] = std::sqrt(dist2[1]);
  }
  return d;
}

double minOverMean(const std::vector<double>& d) {
  double sum = 0;
  for (double v : d) sum += v;
  return *std::min_element(d.begin(), d.end()) / (sum / d.size());
}

TEST(Surfelize, IcosphereExactCountOnMeshOutwardBlueNoise) {
  const Mesh mesh = icosphere(4);
  ASSERT_EQ(mesh.triangles.size(), 5120u);
  SurfelizeOptions options;
  options.count = 4000;
  Result<SurfelSet> s = surfelize(mesh, options);
  ASSERT_TRUE(s.ok()) << s.status().toString();
  ASSERT_EQ(s->size(), 4000u);
  ASSERT_TRUE(s->consistent());
  ASSERT_TRUE(s->hasNormals());
  ASSERT_TRUE(s->hasRadii());
  EXPECT_FALSE(s->hasColors());
  for (std::size_t i = 0; i < s->size(); ++i) {
    const Eigen::Vector3d& p = s->position[i];
    const int t = containingTriangle(mesh, p, 1e-9);
    ASSERT_GE(t, 0) << "surfel " << i << " is off the mesh";
    EXPECT_LT((s->normal[i] - faceNormal(mesh, mesh.triangles[t])).norm(), 1e-12);
    EXPECT_NEAR(s->normal[i].norm(), 1.0, 1e-12);
    EXPECT_GT(s->normal[i].dot(p.normalized()), 0.99);
  }
  const double blue = minOverMean(nearestDistances(s->position));
  options.oversampling = 1.0;  // no elimination: plain area-uniform random samples
  Result<SurfelSet> plain = surfelize(mesh, options);
  ASSERT_TRUE(plain.ok());
  const double random = minOverMean(nearestDistances(plain->position));
  EXPECT_GE(blue, 0.5);
  EXPECT_LT(random, 0.2);
  EXPECT_GT(blue, 3 * random);

  // The radius rule is estimateRadii's.
  SurfelSet copy = *s;
  copy.radius.clear();
  ASSERT_TRUE(estimateRadii(copy).ok());
  EXPECT_EQ(copy.radius, s->radius);
}

TEST(Surfelize, CubeSamplesLieOnFacesWithAxisNormals) {
  const Mesh mesh = cube();
  SurfelizeOptions options;
  options.count = 3000;
  options.seed = 7;
  Result<SurfelSet> s = surfelize(mesh, options);
  ASSERT_TRUE(s.ok()) << s.status().toString();
  ASSERT_EQ(s->size(), 3000u);
  std::array<int, 6> per_face{};
  for (std::size_t i = 0; i < s->size(); ++i) {
    const Eigen::Vector3d& p = s->position[i];
    int axis = 0;
    p.cwiseAbs().maxCoeff(&axis);
    EXPECT_NEAR(std::abs(p[axis]), 1.0, 1e-12);
    EXPECT_LE(p.cwiseAbs().maxCoeff(), 1.0 + 1e-12);
    Eigen::Vector3d expected = Eigen::Vector3d::Zero();
    expected[axis] = p[axis] > 0 ? 1.0 : -1.0;
    EXPECT_LT((s->normal[i] - expected).norm(), 1e-15) << i;
    ++per_face[2 * axis + (p[axis] > 0)];
  }
  for (int f : per_face) EXPECT_NEAR(f, 500, 60);  // equal areas get equal shares
  EXPECT_GE(minOverMean(nearestDistances(s->position)), 0.5);
}

TEST(Surfelize, DeterministicPerSeedAndThreadCount) {
  const Mesh mesh = icosphere(3);
  SurfelizeOptions options;
  options.count = 2000;
  options.seed = 42;
  Result<SurfelSet> a = surfelize(mesh, options);
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  Result<SurfelSet> b = surfelize(mesh, options);
  omp_set_num_threads(std::max(threads, 2));
  Result<SurfelSet> c = surfelize(mesh, options);
  omp_set_num_threads(threads);
  options.seed = 43;
  Result<SurfelSet> d = surfelize(mesh, options);
  ASSERT_TRUE(a.ok() && b.ok() && c.ok() && d.ok());
  EXPECT_EQ(a->position, b->position);
  EXPECT_EQ(a->position, c->position);
  EXPECT_EQ(a->normal, b->normal);
  EXPECT_EQ(a->radius, b->radius);
  EXPECT_EQ(a->radius, c->radius);
  ASSERT_EQ(d->size(), a->size());
  std::size_t same = 0;
  for (std::size_t i = 0; i < a->size(); ++i) same += a->position[i] == d->position[i];
  EXPECT_EQ(same, 0u);
}

TEST(Surfelize, TextureColourIsSampledAtTheInterpolatedUv) {
  Mesh mesh = planeGrid(8);
  mesh.texture = gradientTexture(32, 16);
  ASSERT_TRUE(mesh.hasTexture());
  SurfelizeOptions options;
  options.count = 2000;
  Result<SurfelSet> s = surfelize(mesh, options);
  ASSERT_TRUE(s.ok()) << s.status().toString();
  ASSERT_TRUE(s->hasColors());
  for (std::size_t i = 0; i < s->size(); ++i) {
    const Eigen::Vector3d& p = s->position[i];
    EXPECT_EQ(s->normal[i], Eigen::Vector3d::UnitZ());
    // uv equals (x, y) on this grid, computed by the same interpolation.
    EXPECT_EQ(s->color[i], sampleTexture(mesh.texture, p.x(), p.y())) << i;
    if (p.x() > 0.5 / 32 && p.x() < 1 - 0.5 / 32) {
      EXPECT_NEAR(s->color[i].x(), p.x(), 0.6 / 255);
    }
    if (p.y() > 0.5 / 16 && p.y() < 1 - 0.5 / 16) {
      EXPECT_NEAR(s->color[i].y(), p.y(), 0.6 / 255);
    }
    EXPECT_NEAR(s->color[i].z(), 77.0 / 255, 1e-6);
  }
}

TEST(Surfelize, VertexColoursAreInterpolated) {
  Mesh mesh = planeGrid(4);
  mesh.corner_uv.clear();
  for (const Eigen::Vector3d& p : mesh.vertices.position)
    mesh.vertices.color.push_back(Eigen::Vector3f(float(p.x()), float(p.y()), 0.5f));
  SurfelizeOptions options;
  options.count = 500;
  Result<SurfelSet> s = surfelize(mesh, options);
  ASSERT_TRUE(s.ok());
  ASSERT_TRUE(s->hasColors());
  for (std::size_t i = 0; i < s->size(); ++i) {
    EXPECT_NEAR(s->color[i].x(), s->position[i].x(), 1e-6);
    EXPECT_NEAR(s->color[i].y(), s->position[i].y(), 1e-6);
    EXPECT_NEAR(s->color[i].z(), 0.5, 1e-6);
  }
}

TEST(Surfelize, RejectsImpossibleRequests) {
  SurfelizeOptions options;
  options.count = 0;
  Result<SurfelSet> zero = surfelize(cube(), options);
  ASSERT_FALSE(zero.ok());
  EXPECT_EQ(zero.status().code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(zero.status().message().find("count"), std::string::npos);

  Mesh points = cube();
  points.triangles.clear();
  Result<SurfelSet> no_faces = surfelize(points, {});
  ASSERT_FALSE(no_faces.ok());
  EXPECT_EQ(no_faces.status().code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(no_faces.status().message().find("no triangles"), std::string::npos);

  Mesh flat = cube();
  for (Eigen::Vector3d& p : flat.vertices.position) p = Eigen::Vector3d(1, 2, 3);
  Result<SurfelSet> no_area = surfelize(flat, {});
  ASSERT_FALSE(no_area.ok());
  EXPECT_EQ(no_area.status().code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(no_area.status().message().find("area"), std::string::npos);

  Mesh bad = cube();
  bad.triangles[3][2] = 8;
  Result<SurfelSet> out_of_range = surfelize(bad, {});
  ASSERT_FALSE(out_of_range.ok());
  EXPECT_EQ(out_of_range.status().code(), ErrorCode::kIndexOutOfRange);

  options.count = 10;
  options.oversampling = 0.5;
  EXPECT_EQ(surfelize(cube(), options).status().code(), ErrorCode::kInvalidArgument);
}

TEST(Surfelize, SingleSurfelHasTheRadiusOfTheArea) {
  SurfelizeOptions options;
  options.count = 1;
  Result<SurfelSet> s = surfelize(cube(), options);
  ASSERT_TRUE(s.ok());
  ASSERT_EQ(s->size(), 1u);
  EXPECT_NEAR(s->radius[0], std::sqrt(24.0 / std::numbers::pi), 1e-12);
}

TEST(SurfelizeTexture, ExactAtPixelCentresAndHalfway) {
  Image image;
  image.width = 4;
  image.height = 3;
  for (int i = 0; i < 4 * 3 * 3; ++i) image.rgb.push_back(static_cast<uint8_t>(7 * i + 3));
  auto pixel = [&](int x, int y) -> Eigen::Vector3f {
    const uint8_t* p = &image.rgb[3 * (y * 4 + x)];
    return Eigen::Vector3f(p[0] / 255.0f, p[1] / 255.0f, p[2] / 255.0f);
  };
  auto centreU = [](int x) { return (x + 0.5) / 4; };
  auto centreV = [](int y) { return 1.0 - (y + 0.5) / 3; };  // row 0 is the top, v = 1
  for (int y = 0; y < 3; ++y)
    for (int x = 0; x < 4; ++x)
      EXPECT_LT((sampleTexture(image, centreU(x), centreV(y)) - pixel(x, y)).norm(), 1e-6) << x << "," << y;
  for (int y = 0; y < 3; ++y)
    for (int x = 0; x + 1 < 4; ++x) {
      const Eigen::Vector3f half = 0.5f * (pixel(x, y) + pixel(x + 1, y));
      EXPECT_LT((sampleTexture(image, (x + 1.0) / 4, centreV(y)) - half).norm(), 1e-6);
    }
  for (int y = 0; y + 1 < 3; ++y) {
    const Eigen::Vector3f half = 0.5f * (pixel(2, y) + pixel(2, y + 1));
    EXPECT_LT((sampleTexture(image, centreU(2), 1.0 - (y + 1.0) / 3) - half).norm(), 1e-6);
  }
  const Eigen::Vector3f quad = 0.25f * (pixel(1, 0) + pixel(2, 0) + pixel(1, 1) + pixel(2, 1));
  EXPECT_LT((sampleTexture(image, 0.5, 2.0 / 3) - quad).norm(), 1e-6);
  // Clamped at the border: the outer half pixel is the edge pixel.
  EXPECT_LT((sampleTexture(image, 0.0, 0.0) - pixel(0, 2)).norm(), 1e-6);
  EXPECT_LT((sampleTexture(image, 1.0, 1.0) - pixel(3, 0)).norm(), 1e-6);
  // Outside [0, 1]: repeat.
  EXPECT_LT((sampleTexture(image, centreU(1) + 2, centreV(1) - 1) - pixel(1, 1)).norm(), 1e-6);
  EXPECT_LT((sampleTexture(image, centreU(3) - 1, centreV(0) + 3) - pixel(3, 0)).norm(), 1e-6);
}

TEST(SurfelizeTexture, VAxisPointsUp) {
  Image image;
  image.width = 1;
  image.height = 2;
  image.rgb = {255, 0, 0, /* top */ 0, 0, 255 /* bottom */};
  EXPECT_EQ(sampleTexture(image, 0.5, 0.25), Eigen::Vector3f(0, 0, 1));
  EXPECT_EQ(sampleTexture(image, 0.5, 0.75), Eigen::Vector3f(1, 0, 0));
  EXPECT_LT((sampleTexture(image, 0.5, 0.5) - Eigen::Vector3f(0.5f, 0, 0.5f)).norm(), 1e-6);
}

// Closest point on triangle abc to p (Ericson, Real-Time Collision Detection, 5.1.5).
Eigen::Vector3d closestOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                  const Eigen::Vector3d& c, Eigen::Vector3d& bary) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return bary = {1, 0, 0}, a;
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return bary = {0, 1, 0}, b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    return bary = {1 - v, v, 0}, a + v * ab;
  }
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return bary = {0, 0, 1}, c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    return bary = {1 - w, 0, w}, a + w * ac;
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return bary = {0, 1 - w, w}, b + w * (c - b);
  }
  const double denom = 1 / (va + vb + vc);
  const double v = vb * denom, w = vc * denom;
  return bary = {1 - v - w, v, w}, a + ab * v + ac * w;
}

TEST(Surfelize, SpotTexturedCow) {
  const std::string dir = std::string(SURFELWAVE_SHARED_DATA) + "/spot";
  if (!std::filesystem::exists(dir + "/spot_triangulated.obj") || !std::filesystem::exists(dir + "/spot_texture.png"))
    GTEST_SKIP() << "shared model missing: " << dir << "/spot_triangulated.obj, spot_texture.png";
  Result<Mesh> read = readObj(dir + "/spot_triangulated.obj");
  ASSERT_TRUE(read.ok()) << read.status().toString();
  Mesh mesh = std::move(*read);
  Result<Image> texture = readPng(dir + "/spot_texture.png");
  ASSERT_TRUE(texture.ok()) << texture.status().toString();
  mesh.texture = std::move(*texture);
  ASSERT_TRUE(mesh.hasTexture());
  const auto& x = mesh.vertices.position;

  // Closed and consistently oriented with positive signed volume: face normals point outward.
  double volume = 0;
  for (const Tri& t : mesh.triangles) volume += x[t[0]].dot(x[t[1]].cross(x[t[2]])) / 6;
  EXPECT_GT(volume, 0.0);

  SurfelizeOptions options;
  options.count = 20000;
  Result<SurfelSet> s = surfelize(mesh, options);
  ASSERT_TRUE(s.ok()) << s.status().toString();
  ASSERT_EQ(s->size(), 20000u);
  ASSERT_TRUE(s->consistent());
  ASSERT_TRUE(s->hasColors());

  // Each surfel's normal is the outward normal of a triangle that contains it; find it among
  // the triangles whose centroid is near.
  std::vector<Eigen::Vector3d> centroid;
  for (const Tri& t : mesh.triangles) centroid.push_back((x[t[0]] + x[t[1]] + x[t[2]]) / 3);
  const PointKdTree tree(centroid);
  constexpr std::size_t kNear = 48;
  std::vector<uint32_t> index(kNear);
  std::vector<double> dist2(kNear);
  std::size_t agree = 0;
  for (std::size_t i = 0; i < s->size(); ++i) {
    EXPECT_NEAR(s->normal[i].norm(), 1.0, 1e-12);
    const std::size_t found = tree.knn(s->position[i], kNear, index.data(), dist2.data());
    double best = std::numeric_limits<double>::infinity();
    uint32_t nearest = 0;
    auto consider = [&](uint32_t t) {
      const Tri& tri = mesh.triangles[t];
      Eigen::Vector3d bary;
      const double d =
          (closestOnTriangle(s->position[i], x[tri[0]], x[tri[1]], x[tri[2]], bary) - s->position[i]).norm();
      if (d < best) best = d, nearest = t;
    };
    for (std::size_t a = 0; a < found; ++a) consider(index[a]);
    if (best > 1e-9)  // a large triangle whose centroid is far: look at them all
      for (uint32_t t = 0; t < mesh.triangles.size(); ++t) consider(t);
    EXPECT_LT(best, 1e-9) << "surfel " << i;
    agree += s->normal[i].dot(faceNormal(mesh, mesh.triangles[nearest])) > 1 - 1e-9;
  }
  EXPECT_EQ(agree, s->size());

  // Colour: the texture at the UV of the closest point on the mesh (brute force), every 100th.
  for (std::size_t i = 0; i < s->size(); i += 100) {
    const Eigen::Vector3d& p = s->position[i];
    double best = std::numeric_limits<double>::infinity();
    Eigen::Vector2d best_uv;
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
      const Tri& tri = mesh.triangles[t];
      Eigen::Vector3d bary;
      const double d = (closestOnTriangle(p, x[tri[0]], x[tri[1]], x[tri[2]], bary) - p).squaredNorm();
      if (d < best) {
        best = d;
        const auto& c = mesh.corner_uv[t];
        best_uv = bary[0] * mesh.uv[c[0]] + bary[1] * mesh.uv[c[1]] + bary[2] * mesh.uv[c[2]];
      }
    }
    const Eigen::Vector3f expected = sampleTexture(mesh.texture, best_uv.x(), best_uv.y());
    EXPECT_LT((s->color[i] - expected).cwiseAbs().maxCoeff(), 2.0 / 255) << "surfel " << i;
  }
}

}  // namespace
}  // namespace surfelwave
