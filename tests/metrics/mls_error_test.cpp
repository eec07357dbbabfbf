// MLS projection and error (paper §4.2) on analytic shapes: spheres with true normals, offset
// copies, a plane; the self-error, the known bias of the MLS surface, errors and determinism.
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <vector>

#include "surfelwave/metrics.h"
#include "surfelwave/prep.h"
#include "util/random.h"

namespace surfelwave {
namespace {

// n points on a sphere of the given radius by the Fibonacci spiral, true (outward) normals.
SurfelSet fibonacciSphere(int n, double radius) {
  SurfelSet set;
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - (2.0 * i + 1.0) / n, s = std::sqrt(1.0 - z * z), phi = golden * i;
    const Eigen::Vector3d u(s * std::cos(phi), s * std::sin(phi), z);
    set.position.push_back(radius * u);
    set.normal.push_back(u);
  }
  return set;
}

// The same spiral mapped onto the ellipsoid with semi-axes (1, 0.7, 0.5), analytic normals.
SurfelSet fibonacciEllipsoid(int n) {
  SurfelSet set = fibonacciSphere(n, 1.0);
  const Eigen::Vector3d axes(1.0, 0.7, 0.5);
  for (std::size_t i = 0; i < set.size(); ++i) {
    set.position[i] = set.position[i].cwiseProduct(axes);
    set.normal[i] = set.position[i].cwiseQuotient(axes.cwiseProduct(axes)).normalized();
  }
  return set;
}

SurfelSet offsetAlongNormals(SurfelSet set, double delta) {
  for (std::size_t i = 0; i < set.size(); ++i) set.position[i] += delta * set.normal[i];
  return set;
}

TEST(MlsError, SetAgainstItselfIsZero) {
  const SurfelSet sphere = fibonacciSphere(5000, 1.0);
  Result<MlsError> e = mlsError(sphere, sphere);
  ASSERT_TRUE(e.ok()) << e.status().toString();
  EXPECT_LT(e->e_rms, 1e-6);
  EXPECT_GT(e->psnr, 120.0);
  EXPECT_EQ(e->not_converged, 0u);
  EXPECT_EQ(e->isolated, 0u);
  ASSERT_EQ(e->per_point_ref.size(), sphere.size());
  ASSERT_EQ(e->per_point_test.size(), sphere.size());

  // Samples scattered off their own MLS surface (1 % radial noise) still give zero against themselves.
  SurfelSet noisy = sphere;
  for (std::size_t i = 0; i < noisy.size(); ++i) noisy.position[i] *= 1.0 + 0.01 * (uniformAt(3, i) - 0.5);
  Result<MlsError> n = mlsError(noisy, noisy);
  ASSERT_TRUE(n.ok());
  EXPECT_LT(n->e_rms, 1e-6);
}

TEST(MlsError, ConcentricSphereGivesTheRadialOffset) {
  const double delta = 0.01;
  // Same directions, radii 1 and 1 + δ: eq. 4 measures δ·(1 − h²/2R²) here, 0.5 % short of δ.
  const SurfelSet inner = fibonacciSphere(8000, 1.0);
  const SurfelSet outer = fibonacciSphere(8000, 1.0 + delta);
  Result<MlsError> e = mlsError(inner, outer);
  ASSERT_TRUE(e.ok()) << e.status().toString();
  for (std::size_t i = 0; i < inner.size(); ++i) {
    ASSERT_NEAR(e->per_point_ref[i], delta, 0.01 * delta) << i;
    ASSERT_NEAR(e->per_point_test[i], delta, 0.01 * delta) << i;
  }
  EXPECT_NEAR(e->ref_to_test, delta, 0.01 * delta);
  EXPECT_NEAR(e->test_to_ref, delta, 0.01 * delta);
  // The outer box contains the inner one: d_bb is the inner sphere's box diagonal.
  EXPECT_DOUBLE_EQ(e->d_bb, boundingBox(inner.position).diagonal());
  EXPECT_FALSE(e->d_bb_from_reference);
  EXPECT_NEAR(e->e_rms, delta / e->d_bb, 0.01 * delta / e->d_bb);
  EXPECT_NEAR(e->psnr, 20.0 * std::log10(e->d_bb / delta), 0.1);
}

TEST(MlsError, CopyOffsetAlongItsNormalsGivesDeltaOverDbb) {
  const double delta = 0.005;
  const SurfelSet ellipsoid = fibonacciEllipsoid(8000);
  const SurfelSet offset = offsetAlongNormals(ellipsoid, delta);
  Result<MlsError> e = mlsError(ellipsoid, offset);
  ASSERT_TRUE(e.ok()) << e.status().toString();
  EXPECT_NEAR(e->ref_to_test, delta, 0.01 * delta);
  EXPECT_NEAR(e->test_to_ref, delta, 0.01 * delta);
  EXPECT_NEAR(e->d_bb, 2.0 * std::sqrt(1.0 + 0.49 + 0.25), 0.01);
  EXPECT_NEAR(e->e_rms, delta / e->d_bb, 0.01 * delta / e->d_bb);
}

TEST(MlsError, PlaneProjectionMovesPointsByTheirHeight) {
  SurfelSet plane;  // 41 × 41 noise-free samples of z = 0 on [0, 2]², normals +z
  for (int i = 0; i <= 40; ++i)
    for (int j = 0; j <= 40; ++j) {
      plane.position.emplace_back(0.05 * i, 0.05 * j, 0.0);
      plane.normal.emplace_back(0.0, 0.0, 1.0);
    }
  std::vector<Eigen::Vector3d> queries;
  for (int k = 0; k < 500; ++k)
    queries.emplace_back(2.0 * uniformAt(5, 3 * k), 2.0 * uniformAt(5, 3 * k + 1),
                         0.2 * (uniformAt(5, 3 * k + 2) - 0.5));
  Result<std::vector<Eigen::Vector3d>> projected = mlsProject(plane, queries);
  ASSERT_TRUE(projected.ok()) << projected.status().toString();
  for (std::size_t k = 0; k < queries.size(); ++k) {
    EXPECT_NEAR(((*projected)[k] - queries[k]).norm(), std::abs(queries[k].z()), 1e-12) << k;
    EXPECT_NEAR((*projected)[k].z(), 0.0, 1e-12) << k;
  }

  // A parallel copy at height δ: every point's error is δ. The boxes do not overlap in z, so d_bb is
  // the diagonal of the common square.
  const double delta = 0.03;
  SurfelSet lifted = plane;
  for (Eigen::Vector3d& p : lifted.position) p.z() += delta;
  Result<MlsError> e = mlsError(plane, lifted);
  ASSERT_TRUE(e.ok());
  for (double d : e->per_point_ref) ASSERT_NEAR(d, delta, 1e-12);
  for (double d : e->per_point_test) ASSERT_NEAR(d, delta, 1e-12);
  EXPECT_NEAR(e->d_bb, 2.0 * std::sqrt(2.0), 1e-12);
  EXPECT_FALSE(e->d_bb_from_reference);
  EXPECT_NEAR(e->e_rms, delta / (2.0 * std::sqrt(2.0)), 1e-12);
}

TEST(MlsError, PointFarFromTheOtherSurfaceFallsBackToItsNearestSample) {
  SurfelSet plane;  // 11 × 11 samples of z = 0 with spacing 0.1
  for (int i = 0; i <= 10; ++i)
    for (int j = 0; j <= 10; ++j) {
      plane.position.emplace_back(0.1 * i, 0.1 * j, 0.0);
      plane.normal.emplace_back(0.0, 0.0, 1.0);
    }
  SurfelSet far;  // two points beside and 1 above the plane, far beyond 3h of any plane sample
  far.position = {{1.51, 0.52, 1.0}, {1.53, 0.52, 1.0}};
  far.normal.assign(2, Eigen::Vector3d::UnitZ());
  Result<MlsError> e = mlsError(plane, far);
  ASSERT_TRUE(e.ok()) << e.status().toString();
  // Each far point's foot is itself (its own surface is the plane z = 1); with no plane sample within
  // 3h the projection falls back to the nearest sample, (1, 0.5, 0).
  EXPECT_NEAR(e->per_point_test[0], (far.position[0] - Eigen::Vector3d(1.0, 0.5, 0.0)).norm(), 1e-12);
  EXPECT_NEAR(e->per_point_test[1], (far.position[1] - Eigen::Vector3d(1.0, 0.5, 0.0)).norm(), 1e-12);
  EXPECT_EQ(e->isolated, plane.size() + far.size());  // every cross projection, both ways
  EXPECT_TRUE(e->d_bb_from_reference);                // the boxes share no extent on any axis
  EXPECT_NEAR(e->d_bb, std::sqrt(2.0), 1e-12);
}

// Why eq. 4 projects a point onto its own surface first: the MLS surface of samples on a sphere of
// radius R lies about h²/2R inside them (the weighted centroid is inside the sphere).
TEST(MlsError, SphereSamplesLieAboutHSquaredOverTwoRAboveTheirMlsSurface) {
  const SurfelSet sphere = fibonacciSphere(5000, 1.0);
  std::vector<Eigen::Vector3d> samples;
  std::vector<double> expected;
  for (std::size_t i = 0; i < sphere.size(); i += 97) {
    std::vector<double> d;
    for (const Eigen::Vector3d& p : sphere.position) d.push_back((p - sphere.position[i]).norm());
    std::partial_sort(d.begin(), d.begin() + 9, d.end());
    double mean = 0.0;
    for (int k = 1; k <= 8; ++k) mean += d[k] / 8.0;
    const double h = 2.0 * mean;
    samples.push_back(sphere.position[i]);
    expected.push_back(h * h / 2.0);
  }
  Result<std::vector<Eigen::Vector3d>> projected = mlsProject(sphere, samples);
  ASSERT_TRUE(projected.ok());
  for (std::size_t k = 0; k < samples.size(); ++k)
    EXPECT_NEAR(1.0 - (*projected)[k].norm(), expected[k], 0.05 * expected[k]) << k;
}

TEST(MlsError, NeedsNormalsOnBothSetsAndTwoPoints) {
  const SurfelSet sphere = fibonacciSphere(100, 1.0);
  SurfelSet bare = sphere;
  bare.normal.clear();
  Result<MlsError> missing = mlsError(sphere, bare);
  EXPECT_EQ(missing.status().code(), ErrorCode::kMissingProperty);
  EXPECT_NE(missing.status().message().find("test"), std::string::npos);
  EXPECT_EQ(mlsError(bare, sphere).status().code(), ErrorCode::kMissingProperty);
  SurfelSet one;
  one.position = {{0, 0, 0}};
  one.normal = {{0, 0, 1}};
  EXPECT_EQ(mlsError(one, sphere).status().code(), ErrorCode::kInvalidArgument);
  EXPECT_EQ(mlsError(sphere, sphere, {.bandwidth_factor = 0.0}).status().code(), ErrorCode::kInvalidArgument);
  EXPECT_EQ(mlsProject(bare, {}).status().code(), ErrorCode::kMissingProperty);
}

TEST(MlsError, SameResultForAnyThreadCount) {
  const SurfelSet ref = fibonacciEllipsoid(4000);
  SurfelSet test = ref;
  for (std::size_t i = 0; i < test.size(); ++i) test.position[i] += 0.003 * (uniformAt(9, i) - 0.5) * test.normal[i];
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  Result<MlsError> one = mlsError(ref, test);
  omp_set_num_threads(3);
  Result<MlsError> three = mlsError(ref, test);
  omp_set_num_threads(threads);
  ASSERT_TRUE(one.ok() && three.ok());
  EXPECT_EQ(one->per_point_ref, three->per_point_ref);
  EXPECT_EQ(one->per_point_test, three->per_point_test);
  EXPECT_EQ(one->e_rms, three->e_rms);
  EXPECT_GT(one->e_rms, 0.0);
}

// One prepared reference serves many test sets: each measure, in any order, is the one a fresh
// mlsError gives; a bad reference fails in prepare as in mlsError.
TEST(MlsError, APreparedReferenceMeasuresEachTestAsAFreshCallDoes) {
  const SurfelSet ref = fibonacciEllipsoid(3000);
  const SurfelSet near = offsetAlongNormals(ref, 0.002), sphere = fibonacciSphere(2000, 0.9);
  Result<MlsReference> prepared = MlsReference::prepare(ref);
  ASSERT_TRUE(prepared.ok());
  for (int round = 0; round < 2; ++round)
    for (const SurfelSet* test : {&near, &sphere, &ref}) {
      Result<MlsError> reused = prepared->against(*test), fresh = mlsError(ref, *test);
      ASSERT_TRUE(reused.ok() && fresh.ok());
      EXPECT_EQ(reused->e_rms, fresh->e_rms);
      EXPECT_EQ(reused->per_point_ref, fresh->per_point_ref);
      EXPECT_EQ(reused->per_point_test, fresh->per_point_test);
      EXPECT_EQ(reused->d_bb, fresh->d_bb);
    }
  EXPECT_LT(prepared->against(ref)->e_rms, 1e-6);  // 0 up to the projections' stopping tolerance
  EXPECT_GT(prepared->against(sphere)->e_rms, 0.01);
  SurfelSet bare = ref;
  bare.normal.clear();
  EXPECT_EQ(MlsReference::prepare(bare).status().code(), ErrorCode::kMissingProperty);
  EXPECT_EQ(prepared->against(bare).status().code(), ErrorCode::kMissingProperty);
  EXPECT_EQ(MlsReference::prepare(ref, {.bandwidth_factor = -1.0}).status().code(), ErrorCode::kInvalidArgument);
}

TEST(MlsError, RealModelAgainstItselfIsZero) {
  const std::filesystem::path path = std::filesystem::path(SURFELWAVE_SHARED_DATA) / "bunny" / "bunny.off";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "shared model missing: " << path;
  Result<SurfelSet> bunny = loadSurfels(path.string());  // normals estimated from the faces
  ASSERT_TRUE(bunny.ok()) << bunny.status().toString();
  Result<MlsError> e = mlsError(*bunny, *bunny);
  ASSERT_TRUE(e.ok());
  EXPECT_LT(e->e_rms, 1e-6);
  EXPECT_EQ(e->isolated, 0u);
}

}  // namespace
}  // namespace surfelwave
