#include <gtest/gtest.h>
#include <omp.h>

#include <Eigen/SVD>
#include <cmath>
#include <limits>
#include <map>

#include "util/sphere_math.h"
#include "prep/analytic_samples.h"
#include "surfelwave/generate.h"
#include "surfelwave/mapping.h"
#include "surfelwave/prep.h"
#include "util/random.h"
#include "surfelized_shape.h"

namespace surfelwave {
namespace {

Eigen::Vector3d randomUnit(uint64_t stream, uint64_t k) {
  const double z = 2.0 * uniformAt(stream, 2 * k) - 1.0, phi = 2.0 * M_PI * uniformAt(stream, 2 * k + 1);
  const double r = std::sqrt(1.0 - z * z);
  return {r * std::cos(phi), r * std::sin(phi), z};
}

// References chosen by farthest points on exact arcs, rows = exact arcs (as float).
ReferenceSet exactSphereReferences(const std::vector<Eigen::Vector3d>& points, std::size_t n) {
  ReferenceSet refs;
  const std::size_t count = points.size();
  std::vector<double> nearest(count, std::numeric_limits<double>::infinity());
  uint32_t next = 0;
  for (std::size_t t = 0; t < n; ++t) {
    refs.indices.push_back(next);
    for (std::size_t j = 0; j < count; ++j) {
      const double d = arcLength(points[next], points[j]);
      refs.distances.push_back(static_cast<float>(d));
      nearest[j] = std::min(nearest[j], d);
    }
    next = static_cast<uint32_t>(std::max_element(nearest.begin(), nearest.end()) - nearest.begin());
  }
  return refs;
}

// The direct formula of eq. 2 with std::atan2.
double directStress(const ReferenceSet& refs, const SpherePoints& x, double scale) {
  double num = 0.0, den = 0.0;
  for (std::size_t t = 0; t < refs.indices.size(); ++t)
    for (std::size_t j = 0; j < x.size(); ++j) {
      const double delta = refs.row(t)[j] / scale;
      num += std::pow(arcLength(x[refs.indices[t]], x[j]) - delta, 2);
      den += delta * delta;
    }
  return num / den;
}

// A random problem: N points, n references, rows = arcs of another random configuration + noise.
struct RandomProblem {
  ReferenceSet refs;
  SpherePoints x;
};
RandomProblem randomProblem(std::size_t count, std::size_t n, uint64_t seed) {
  RandomProblem p;
  std::vector<Eigen::Vector3d> truth(count);
  for (std::size_t j = 0; j < count; ++j) {
    truth[j] = randomUnit(seed, j);
    p.x.push_back(randomUnit(seed + 1, j));
  }
  for (std::size_t t = 0; t < n; ++t) p.refs.indices.push_back(static_cast<uint32_t>(t * 13 % count));
  for (std::size_t t = 0; t < n; ++t)
    for (std::size_t j = 0; j < count; ++j)
      p.refs.distances.push_back(static_cast<float>(
          1.3 * arcLength(truth[p.refs.indices[t]], truth[j]) * (1.0 + 0.2 * uniformAt(seed + 2, t * count + j))));
  return p;
}

TEST(SphericalMds, StressMatchesTheDirectFormulaIncludingNearAndAntipodalPairs) {
  RandomProblem p = randomProblem(301, 7, 11);  // odd N exercises the padding lane
  // Points almost on, and almost opposite, a reference.
  p.x[5] = (p.x[p.refs.indices[1]] + Eigen::Vector3d(1e-7, -2e-7, 0)).normalized();
  p.x[6] = (-p.x[p.refs.indices[2]] + Eigen::Vector3d(0, 3e-7, 1e-7)).normalized();
  p.x[8] = -p.x[p.refs.indices[3]];
  for (double scale : {0.7, 1.0, 2.5}) {
    const double expected = directStress(p.refs, p.x, scale);
    EXPECT_NEAR(sphericalStress(p.refs, p.x, scale), expected, 1e-13 * expected) << scale;
  }
}

TEST(SphericalMds, TangentGradientMatchesCentralDifferences) {
  const RandomProblem p = randomProblem(157, 6, 3);
  const double scale = 1.3;
  std::vector<Eigen::Vector3d> gradient;
  sphericalStressGradient(p.refs, p.x, scale, gradient);
  ASSERT_EQ(gradient.size(), p.x.size());
  for (std::size_t j = 0; j < p.x.size(); ++j) EXPECT_LT(std::abs(gradient[j].dot(p.x[j])), 1e-15);
  const double h = 1e-5;
  // Single points (references 0 and 13·2 among them) and the whole configuration at once.
  for (std::size_t j : {0ul, 1ul, 26ul, 77ul, 156ul}) {
    Eigen::Vector3d e1, e2;
    tangentBasis(p.x[j], e1, e2);
    for (const Eigen::Vector3d& v : {e1, e2, Eigen::Vector3d(0.6 * e1 - 0.8 * e2)}) {
      SpherePoints plus = p.x, minus = p.x;
      plus[j] = retract(p.x[j], h * v);
      minus[j] = retract(p.x[j], -h * v);
      const double fd = (sphericalStress(p.refs, plus, scale) - sphericalStress(p.refs, minus, scale)) / (2 * h);
      const double analytic = gradient[j].dot(v);
      EXPECT_NEAR(analytic, fd, 1e-5 * std::abs(fd)) << "point " << j;
    }
  }
  SpherePoints plus = p.x, minus = p.x;
  double analytic = 0.0;
  for (std::size_t j = 0; j < p.x.size(); ++j) {
    const Eigen::Vector3d v = projectToTangent(p.x[j], randomUnit(99, j));
    plus[j] = retract(p.x[j], h * v);
    minus[j] = retract(p.x[j], -h * v);
    analytic += gradient[j].dot(v);
  }
  const double fd = (sphericalStress(p.refs, plus, scale) - sphericalStress(p.refs, minus, scale)) / (2 * h);
  EXPECT_NEAR(analytic, fd, 1e-5 * std::abs(fd));
}

// The orthogonal map (rotation or mirror) taking `from` closest to `to`, by SVD (Kabsch).
Eigen::Matrix3d bestOrthogonal(const SpherePoints& from, const std::vector<Eigen::Vector3d>& to) {
  Eigen::Matrix3d m = Eigen::Matrix3d::Zero();
  for (std::size_t j = 0; j < from.size(); ++j) m += to[j] * from[j].transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  return svd.matrixU() * svd.matrixV().transpose();
}

TEST(SphericalMds, PointsOnASphereWithExactArcsMapBackUpToAnOrthogonalMap) {
  const SurfelSet s = analyticSurfels(AnalyticShape::kSphere, Sampling::kRegular);
  const ReferenceSet refs = exactSphereReferences(s.position, 30);
  SphericalMdsOptions options;
  options.scale = GeodesicScale::kFarthestPair;  // max arc = π: scale 1
  SphericalMdsReport report;
  Result<SpherePoints> mapped = sphericalMds(refs, options, &report);
  ASSERT_TRUE(mapped.ok()) << mapped.status().toString();
  EXPECT_NEAR(report.scale, 1.0, 1e-6);
  EXPECT_EQ(report.coverage, 1.0);
  ASSERT_EQ(report.stress.size(), 5u);
  EXPECT_EQ(report.stress[0].step, "references");
  EXPECT_EQ(report.stress[4].step, "restart");
  EXPECT_LT(report.stress.back().stress, 1e-6);
  EXPECT_LT(sphericalStress(refs, *mapped, 1.0), 1e-6);
  // The mirror image has the same stress, so either orientation is a correct answer.
  const Eigen::Matrix3d q = bestOrthogonal(*mapped, s.position);
  double worst = 0.0;
  for (std::size_t j = 0; j < s.size(); ++j) worst = std::max(worst, arcLength(q * (*mapped)[j], s.position[j]));
  EXPECT_LT(worst, 1e-3);
  // Without relaxation the separable step alone already lands on the sphere.
  options.relax_all = false;
  Result<SpherePoints> separable = sphericalMds(refs, options, &report);
  ASSERT_TRUE(separable.ok());
  ASSERT_EQ(report.stress.size(), 3u);
  EXPECT_LT(report.stress.back().stress, 1e-6);
}

struct Ellipsoid {
  SurfelSet surfels;
  SurfelGraph graph;
  ReferenceSet refs;
};
const Ellipsoid& ellipsoid(std::size_t references) {
  static std::map<std::size_t, Ellipsoid> cache;
  auto it = cache.find(references);
  if (it != cache.end()) return it->second;
  Ellipsoid e;
  Result<Mesh> mesh = generateMesh("ellipsoid", 64);
  EXPECT_TRUE(mesh.ok());
  SurfelizeOptions so;
  so.count = 3000;
  Result<SurfelSet> surfels = surfelize(*mesh, so);
  EXPECT_TRUE(surfels.ok());
  e.surfels = std::move(*surfels);
  Result<SurfelGraph> graph = buildSurfelGraph(e.surfels);
  EXPECT_TRUE(graph.ok());
  e.graph = std::move(*graph);
  Result<ReferenceSet> refs = selectReferences(e.graph, references);
  EXPECT_TRUE(refs.ok());
  e.refs = std::move(*refs);
  return cache.emplace(references, std::move(e)).first->second;
}

TEST(SphericalMds, EllipsoidStressFallsStepByStepWithoutFolds) {
  const Ellipsoid& e = ellipsoid(30);
  SphericalMdsReport report;
  Result<SpherePoints> mapped = sphericalMds(e.refs, {}, &report);
  ASSERT_TRUE(mapped.ok()) << mapped.status().toString();
  ASSERT_EQ(mapped->size(), e.surfels.size());
  ASSERT_EQ(report.stress.size(), 5u);
  const char* names[] = {"references", "initial", "separable", "relaxed", "restart"};
  for (int k = 0; k < 5; ++k) EXPECT_EQ(report.stress[k].step, names[k]);
  // "references" is the n × n functional; from step 2 on it is S_D, which only falls.
  for (int k = 2; k < 5; ++k) EXPECT_LE(report.stress[k].stress, report.stress[k - 1].stress) << names[k];
  EXPECT_LT(report.stress[2].stress, 0.9 * report.stress[1].stress);
  EXPECT_LT(report.stress.back().stress, 0.02);
  EXPECT_GE(report.coverage, 0.99);
  EXPECT_GT(report.scale, 0.0);
  EXPECT_NEAR(sphericalStress(e.refs, *mapped, report.scale), report.stress.back().stress,
              1e-9 * report.stress.back().stress);
  for (const Eigen::Vector3d& x : *mapped) ASSERT_NEAR(x.norm(), 1.0, 1e-12);
  EXPECT_EQ(foldedFraction(e.surfels, e.graph, *mapped), 0.0);
  const MappingError error = mappingError(e.graph, *mapped, report.scale);
  EXPECT_LT(error.rms, 0.1);
}

// Runs `run` with 1 and with 2 OpenMP threads and returns both results.
template <class Run>
auto withOneAndTwoThreads(Run&& run) {
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  auto one = run();
  omp_set_num_threads(2);
  auto two = run();
  omp_set_num_threads(threads);
  return std::make_pair(std::move(one), std::move(two));
}

void expectSameMaps(const Result<SpherePoints>& one, const SphericalMdsReport& one_report,
                    const Result<SpherePoints>& two, const SphericalMdsReport& two_report) {
  ASSERT_TRUE(one.ok() && two.ok());
  ASSERT_EQ(one->size(), two->size());
  for (std::size_t j = 0; j < one->size(); ++j) ASSERT_EQ((*one)[j], (*two)[j]) << j;
  ASSERT_EQ(one_report.stress.size(), two_report.stress.size());
  for (std::size_t k = 0; k < one_report.stress.size(); ++k)
    EXPECT_EQ(one_report.stress[k].stress, two_report.stress[k].stress);
  EXPECT_EQ(one_report.scale, two_report.scale);
  EXPECT_EQ(one_report.coverage, two_report.coverage);
}

TEST(SphericalMds, SameOutputWithOneAndTwoThreads) {
  // The ellipsoid: step 1's runs (10 scales × 4 starts) go in parallel.
  const Ellipsoid& e = ellipsoid(30);
  SphericalMdsOptions options;
  options.relax_iterations = 5;
  SphericalMdsReport reports[2];
  int call = 0;
  auto maps = withOneAndTwoThreads([&] { return sphericalMds(e.refs, options, &reports[call++]); });
  expectSameMaps(maps.first, reports[0], maps.second, reports[1]);
  // A problem large enough (n·N ≥ 2^21) for the stress passes and the per-point solves to use
  // threads: 60,000 random points of the sphere with exact arcs to 40 references.
  std::vector<Eigen::Vector3d> points(60000);
  for (std::size_t j = 0; j < points.size(); ++j) points[j] = randomUnit(17, j);
  const ReferenceSet refs = exactSphereReferences(points, 40);
  options.scale = GeodesicScale::kFarthestPair;
  options.relax_iterations = 2;
  call = 0;
  maps = withOneAndTwoThreads([&] { return sphericalMds(refs, options, &reports[call++]); });
  expectSameMaps(maps.first, reports[0], maps.second, reports[1]);
  auto gradients = withOneAndTwoThreads([&] {
    std::vector<Eigen::Vector3d> g;
    sphericalStressGradient(refs, *maps.first, reports[0].scale, g);
    return g;
  });
  EXPECT_EQ(gradients.first, gradients.second);
  auto stresses = withOneAndTwoThreads([&] { return sphericalStress(refs, *maps.first, reports[0].scale); });
  EXPECT_EQ(stresses.first, stresses.second);
}

TEST(SphericalMds, SkipRelaxationIsAskedOnceWithTheSeparableMapAndSkipsStepsFourAndFive) {
  const Ellipsoid& e = ellipsoid(30);
  SphericalMdsOptions options;
  options.relax_iterations = 5;
  SphericalMdsReport report;
  Result<SpherePoints> relaxed = sphericalMds(e.refs, options, &report);
  ASSERT_TRUE(relaxed.ok());
  ASSERT_EQ(report.stress.size(), 5u);
  options.relax_all = false;
  Result<SpherePoints> separable = sphericalMds(e.refs, options, &report);
  ASSERT_TRUE(separable.ok());
  options.relax_all = true;
  int calls = 0;
  SpherePoints seen;
  for (const bool skip : {true, false}) {
    calls = 0;
    options.skip_relaxation = [&](const SpherePoints& map) {
      ++calls;
      seen = map;
      return skip;
    };
    Result<SpherePoints> mapped = sphericalMds(e.refs, options, &report);
    ASSERT_TRUE(mapped.ok());
    EXPECT_EQ(calls, 1);
    EXPECT_EQ(seen, *separable);
    EXPECT_EQ(report.stress.size(), skip ? 3u : 5u);
    EXPECT_EQ(*mapped, skip ? *separable : *relaxed);
  }
  EXPECT_NE(*relaxed, *separable);
}

TEST(SphericalMds, MapToSphereSkipsTheRelaxationOfAMapFoldedBeyondTheFactor) {
  const SurfelSet s = surfelizedShape("ellipsoid", 3000);
  MappingOptions options;
  options.references = 30;
  options.topology = false;
  MappingReport report;
  // The factor against rebuild_folded: a negative one skips always, a huge one never.
  for (const double factor : {-1.0, 1e9}) {
    options.skip_relaxation_factor = factor;
    ASSERT_TRUE(mapToSphere(s, options, &report).ok());
    EXPECT_EQ(report.mds.stress.size(), factor < 0.0 ? 3u : 5u) << factor;
    EXPECT_EQ(report.folded_fraction, 0.0);
  }
  auto smoothed = [&] {
    return std::any_of(report.steps.begin(), report.steps.end(), [](const StageTime& t) { return t.stage == "smoothing"; });
  };
  EXPECT_TRUE(smoothed());
  // Without fold removal the MDS map is the result (the paper's method): always relaxed, and not
  // smoothed.
  options.remove_folds = false;
  options.skip_relaxation_factor = -1.0;
  ASSERT_TRUE(mapToSphere(s, options, &report).ok());
  EXPECT_EQ(report.mds.stress.size(), 5u);
  EXPECT_FALSE(smoothed());
}

TEST(SphericalMds, ScaleOptionsFollowTheirDefinitions) {
  const Ellipsoid& e = ellipsoid(30);
  float farthest = 0.0f;
  std::vector<float> eccentricity;
  for (std::size_t t = 0; t < e.refs.indices.size(); ++t) {
    const float* row = e.refs.row(t);
    eccentricity.push_back(*std::max_element(row, row + e.refs.surfelCount()));
    farthest = std::max(farthest, eccentricity.back());
  }
  std::sort(eccentricity.begin(), eccentricity.end());
  SphericalMdsOptions options;
  options.relax_all = false;
  SphericalMdsReport report;
  options.scale = GeodesicScale::kFarthestPair;
  ASSERT_TRUE(sphericalMds(e.refs, options, &report).ok());
  EXPECT_DOUBLE_EQ(report.scale, farthest / M_PI);
  options.scale = GeodesicScale::kMedianEccentricity;
  ASSERT_TRUE(sphericalMds(e.refs, options, &report).ok());
  EXPECT_DOUBLE_EQ(report.scale, 0.5 * (double(eccentricity[14]) + double(eccentricity[15])) / M_PI);
  options.scale = GeodesicScale::kFitted;
  ASSERT_TRUE(sphericalMds(e.refs, options, &report).ok());
  const double factor = report.scale / (farthest / M_PI);
  EXPECT_NEAR(factor * 10.0, std::round(factor * 10.0), 1e-9);
  EXPECT_GE(factor, 0.6 - 1e-12);
  EXPECT_LE(factor, 1.5 + 1e-12);
  EXPECT_GE(report.coverage, 0.99);
}

TEST(SphericalMds, BaselineGivesFiniteUnitVectors) {
  const Ellipsoid& e = ellipsoid(250);  // more than the 200-reference prefix
  SphericalMdsReport report;
  SphericalMdsOptions options;
  options.starts = 2;
  Result<SpherePoints> mapped = baselineSphericalMds(e.refs, options, &report);
  ASSERT_TRUE(mapped.ok()) << mapped.status().toString();
  ASSERT_EQ(mapped->size(), e.surfels.size());
  for (const Eigen::Vector3d& x : *mapped) {
    ASSERT_TRUE(x.allFinite());
    ASSERT_NEAR(x.norm(), 1.0, 1e-12);
  }
  ASSERT_EQ(report.stress.size(), 2u);
  EXPECT_EQ(report.stress[0].step, "references");
  EXPECT_EQ(report.stress[1].step, "initial");
  EXPECT_LT(report.stress[0].stress, 0.01);
  EXPECT_LT(report.stress[1].stress, 0.02);
  EXPECT_GE(report.coverage, 0.99);
  // The references keep their step-1 images; interpolation reproduces a reference's point.
  EXPECT_NEAR(sphericalStress(e.refs, *mapped, report.scale), report.stress[1].stress, 1e-9);
}

TEST(SphericalMds, RefusesTooFewReferencesAndInfiniteDistances) {
  RandomProblem p = randomProblem(50, 2, 5);
  Result<SpherePoints> few = sphericalMds(p.refs);
  ASSERT_FALSE(few.ok());
  EXPECT_EQ(few.status().code(), ErrorCode::kInvalidArgument);
  p = randomProblem(50, 4, 5);
  p.refs.distances[3 * 50 + 17] = std::numeric_limits<float>::infinity();
  Result<SpherePoints> cut = sphericalMds(p.refs);
  ASSERT_FALSE(cut.ok());
  EXPECT_EQ(cut.status().code(), ErrorCode::kDisconnected);
  EXPECT_FALSE(baselineSphericalMds(p.refs).ok());
}

}  // namespace
}  // namespace surfelwave
