#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <string>
#include <utility>
#include <vector>

#include "prep/analytic_samples.h"
#include "surfelwave/generate.h"
#include "surfelwave/mapping.h"
#include "surfelwave/prep.h"
#include "surfelized_shape.h"

namespace surfelwave {
namespace {

struct Problem {
  SurfelSet surfels;
  SurfelGraph graph;
  ReferenceSet refs;
  double scale = 1.0;  // scale A: the farthest pair maps to antipodes
};

Problem makeProblem(SurfelSet surfels, std::size_t references) {
  Problem p;
  p.surfels = std::move(surfels);
  Result<SurfelGraph> graph = buildSurfelGraph(p.surfels);
  EXPECT_TRUE(graph.ok());
  p.graph = std::move(*graph);
  Result<ReferenceSet> refs = selectReferences(p.graph, references);
  EXPECT_TRUE(refs.ok());
  p.refs = std::move(*refs);
  p.scale = *std::max_element(p.refs.distances.begin(), p.refs.distances.end()) / std::numbers::pi;
  return p;
}

Problem generated(const std::string& shape, std::size_t count, std::size_t references) {
  return makeProblem(surfelizedShape(shape, count), references);
}

double maxUnitError(const SpherePoints& x) {
  double e = 0.0;
  for (const auto& p : x) e = std::max(e, std::abs(p.norm() - 1.0));
  return e;
}

bool hasStep(const FoldFreeReport& report, const std::string& name) {
  return std::any_of(report.stress.begin(), report.stress.end(), [&](const StressStep& s) { return s.step == name; });
}

double stressOf(const FoldFreeReport& report, const std::string& name) {
  for (const StressStep& s : report.stress)
    if (s.step == name) return s.stress;
  return -1.0;
}

TEST(FoldFree, UnitSphereMapsToItselfUpToTheGraphError) {
  // The map of the unit sphere onto itself is an isometry; what is left is the zig-zag of graph
  // geodesics (mappingError of the identity is about 0.01, see mapping_quality_test).
  Problem p = makeProblem(analyticSurfels(AnalyticShape::kSphere, Sampling::kRandom, 3), 30);
  FoldFreeReport report;
  Result<SpherePoints> map = foldFreeMap(p.surfels, p.graph, p.refs, p.scale, {}, {}, &report);
  ASSERT_TRUE(map.ok()) << map.status().toString();
  EXPECT_EQ(foldedFraction(p.surfels, p.graph, *map), 0.0);
  EXPECT_LT(maxUnitError(*map), 1e-12);
  const double identity = mappingError(p.graph, p.surfels.position, p.scale).rms;
  const double error = mappingError(p.graph, *map, p.scale).rms;
  EXPECT_LT(error, 0.03);
  EXPECT_LT(error, identity + 0.015);
}

TEST(FoldFree, EllipsoidFromScratchHasNoFolds) {
  Problem p = generated("ellipsoid", 3000, 30);
  FoldFreeReport report;
  Result<SpherePoints> map = foldFreeMap(p.surfels, p.graph, p.refs, p.scale, {}, {}, &report);
  ASSERT_TRUE(map.ok()) << map.status().toString();
  ASSERT_EQ(map->size(), p.surfels.size());
  EXPECT_EQ(foldedFraction(p.surfels, p.graph, *map), 0.0);
  EXPECT_EQ(report.folded_after, 0.0);
  EXPECT_LT(maxUnitError(*map), 1e-12);
  // The steps are logged with S_D. Centring the harmonic map does most for S_D; the relaxation
  // lowers the relative errors that eq. 3 counts (S_D may rise a little).
  ASSERT_TRUE(hasStep(report, "harmonic"));
  ASSERT_TRUE(hasStep(report, "centred"));
  ASSERT_TRUE(hasStep(report, "relaxed"));
  EXPECT_LT(stressOf(report, "centred"), 0.5 * stressOf(report, "harmonic"));
  EXPECT_LT(stressOf(report, "relaxed"), 0.5 * stressOf(report, "harmonic"));
  EXPECT_LT(mappingError(p.graph, *map, p.scale).rms, 0.2);
  EXPECT_GT(report.ms, 0.0);
}

TEST(FoldFree, BlobFromScratchHasNoFoldsAndLowError) {
  Problem p = generated("blob", 4000, 30);
  FoldFreeReport report;
  Result<SpherePoints> map = foldFreeMap(p.surfels, p.graph, p.refs, p.scale, {}, {}, &report);
  ASSERT_TRUE(map.ok()) << map.status().toString();
  EXPECT_EQ(foldedFraction(p.surfels, p.graph, *map), 0.0);
  EXPECT_LT(maxUnitError(*map), 1e-12);
  EXPECT_LT(mappingError(p.graph, *map, p.scale).rms, 0.1);
}

TEST(FoldFree, TheStepLogCountsTimeAndNewtonStepsAndALooserStopTakesFewerSteps) {
  Problem p = generated("ellipsoid", 3000, 30);
  std::vector<std::pair<std::string, double>> announced;
  auto run = [&](double relax_stop, FoldFreeReport& report) {
    FoldFreeOptions options;
    options.relax_stop = relax_stop;
    options.progress = [&](const std::string& step, double fraction) { announced.emplace_back(step, fraction); };
    Result<SpherePoints> map = foldFreeMap(p.surfels, p.graph, p.refs, p.scale, {}, options, &report);
    EXPECT_TRUE(map.ok()) << map.status().toString();
    EXPECT_EQ(report.folded_after, 0.0);
    return map.ok() ? *map : SpherePoints{};
  };
  FoldFreeReport strict, loose;
  const SpherePoints strict_map = run(1e-6, strict), loose_map = run(1e-2, loose);
  for (const FoldFreeReport* report : {&strict, &loose}) {
    ASSERT_TRUE(hasStep(*report, "relaxed"));
    // Times and step counts are cumulative from the map's start, and within its time.
    for (std::size_t k = 1; k < report->stress.size(); ++k) {
      EXPECT_GE(report->stress[k].ms, report->stress[k - 1].ms);
      EXPECT_GE(report->stress[k].newton_steps, report->stress[k - 1].newton_steps);
    }
    EXPECT_EQ(report->stress.front().newton_steps, 0);  // the harmonic start takes no Newton step
    EXPECT_LE(report->stress.back().ms, report->ms);
  }
  // Ten steps at least (the stopping test looks back ten), and fewer when the stop is looser.
  EXPECT_GE(loose.stress.back().newton_steps, 10);
  EXPECT_LT(loose.stress.back().newton_steps, strict.stress.back().newton_steps);
  EXPECT_LE(stressOf(strict, "relaxed"), stressOf(loose, "relaxed") * (1.0 + 1e-9));
  EXPECT_LT(mappingError(p.graph, loose_map, p.scale).rms, 0.2);
  // Built from scratch, each map announces its one long step: the relaxation of every surfel.
  const std::pair<std::string, double> relaxing{"relaxing 3000 surfels", 0.1};
  EXPECT_EQ(announced, (std::vector<std::pair<std::string, double>>{relaxing, relaxing}));
}

// Median over surfels of the RMS residual of the least-squares linear map from the tangent-plane
// offsets of the graph neighbours to their offsets on the sphere, relative to the RMS offset:
// 0 for a map that is linear at the scale of the spacing, near 1 for one that is noise there.
double roughness(const Problem& p, const SpherePoints& x) {
  std::vector<double> ratio;
  for (uint32_t i = 0; i < p.surfels.size(); ++i) {
    const Eigen::Vector3d n = p.surfels.normal[i];
    const Eigen::Vector3d e1 = n.unitOrthogonal(), e2 = n.cross(e1);
    Eigen::Matrix2d gram = Eigen::Matrix2d::Zero();
    Eigen::Matrix<double, 3, 2> cross = Eigen::Matrix<double, 3, 2>::Zero();
    double total = 0.0;
    const auto nbrs = p.graph.neighbours(i);
    for (uint32_t j : nbrs) {
      const Eigen::Vector3d d = p.surfels.position[j] - p.surfels.position[i];
      const Eigen::Vector2d a(d.dot(e1), d.dot(e2));
      gram += a * a.transpose();
      cross += (x[j] - x[i]) * a.transpose();
      total += (x[j] - x[i]).squaredNorm();
    }
    if (nbrs.size() < 3 || !(total > 0.0)) continue;
    const Eigen::Matrix<double, 3, 2> m = cross * gram.inverse();
    double residual = 0.0;
    for (uint32_t j : nbrs) {
      const Eigen::Vector3d d = p.surfels.position[j] - p.surfels.position[i];
      residual += (x[j] - x[i] - m * Eigen::Vector2d(d.dot(e1), d.dot(e2))).squaredNorm();
    }
    ratio.push_back(std::sqrt(residual / total));
  }
  std::nth_element(ratio.begin(), ratio.begin() + ratio.size() / 2, ratio.end());
  return ratio[ratio.size() / 2];
}

TEST(FoldFree, SmoothingMakesTheMapLessRoughWithoutFoldsOrMoreError) {
  // The subset path (from 20000 surfels), whose untangling roughens the map.
  Problem p = generated("blob", 20500, 30);
  Result<SpherePoints> rough = foldFreeMap(p.surfels, p.graph, p.refs, p.scale, {});
  ASSERT_TRUE(rough.ok()) << rough.status().toString();
  ASSERT_EQ(foldedFraction(p.surfels, p.graph, *rough), 0.0);
  SpherePoints smooth = *rough;
  smoothSphereMap(p.surfels, p.graph, MappingOptions{}.smoothing_sweeps, smooth);
  EXPECT_EQ(foldedFraction(p.surfels, p.graph, smooth), 0.0);
  EXPECT_LT(maxUnitError(smooth), 1e-12);
  const double rough_roughness = roughness(p, *rough), smooth_roughness = roughness(p, smooth);
  EXPECT_LT(smooth_roughness, 0.85 * rough_roughness) << rough_roughness;
  EXPECT_LT(mappingError(p.graph, smooth, p.scale).rms, 1.01 * mappingError(p.graph, *rough, p.scale).rms);
  // A map mirrored as a whole is smoothed the same way, mirrored.
  SpherePoints mirrored = *rough;
  for (auto& x : mirrored) x.x() = -x.x();
  smoothSphereMap(p.surfels, p.graph, MappingOptions{}.smoothing_sweeps, mirrored);
  for (auto& x : mirrored) x.x() = -x.x();
  double largest = 0.0;
  for (std::size_t i = 0; i < smooth.size(); ++i) largest = std::max(largest, (mirrored[i] - smooth[i]).norm());
  EXPECT_LT(largest, 1e-12);
  // A map linear at the spacing's scale does not move: the unit sphere onto itself.
  Problem sphere = makeProblem(analyticSurfels(AnalyticShape::kSphere, Sampling::kRandom, 3), 5);
  SpherePoints identity = sphere.surfels.position;
  smoothSphereMap(sphere.surfels, sphere.graph, 5, identity);
  double moved = 0.0;
  for (std::size_t i = 0; i < identity.size(); ++i) moved = std::max(moved, (identity[i] - sphere.surfels.position[i]).norm());
  EXPECT_LT(moved, 1e-3) << moved;
}

TEST(FoldFree, MirroredCapIsRepairedLocally) {
  Problem p = generated("blob", 3000, 30);
  Result<SpherePoints> clean = foldFreeMap(p.surfels, p.graph, p.refs, p.scale, {});
  ASSERT_TRUE(clean.ok());
  // Fold a cap over: reflect the points beyond the plane x·u = 0.6 in that plane.
  const Eigen::Vector3d u = Eigen::Vector3d(1, 2, 3).normalized();
  SpherePoints folded = *clean;
  for (auto& x : folded)
    if (x.dot(u) > 0.6) x = (x - 2.0 * (x.dot(u) - 0.6) * u).normalized();
  const double before = foldedFraction(p.surfels, p.graph, folded);
  ASSERT_GT(before, 0.05);
  const double error_clean = mappingError(p.graph, *clean, p.scale).rms;
  const double error_folded = mappingError(p.graph, folded, p.scale).rms;
  FoldFreeReport report;
  Result<SpherePoints> repaired = foldFreeMap(p.surfels, p.graph, p.refs, p.scale, folded, {}, &report);
  ASSERT_TRUE(repaired.ok());
  EXPECT_EQ(foldedFraction(p.surfels, p.graph, *repaired), 0.0);
  EXPECT_DOUBLE_EQ(report.folded_before, before);
  EXPECT_EQ(report.folded_after, 0.0);
  EXPECT_TRUE(hasStep(report, "repaired"));
  EXPECT_FALSE(hasStep(report, "rebuilt-harmonic"));
  EXPECT_LT(maxUnitError(*repaired), 1e-12);
  // The repair lowers the error of the folded map (0.17 → 0.12 here; the clean map has 0.05: the
  // refilled cap settles in another local minimum of the stress).
  const double error_repaired = mappingError(p.graph, *repaired, p.scale).rms;
  EXPECT_LT(error_repaired, error_folded - 0.02);
  EXPECT_GT(error_repaired, error_clean);
  // Surfels far from the cap are not moved.
  std::size_t moved = 0;
  for (std::size_t i = 0; i < folded.size(); ++i)
    if ((*clean)[i].dot(u) < 0.0 && (*repaired)[i] != folded[i]) ++moved;
  EXPECT_EQ(moved, 0u);
}

TEST(FoldFree, MirroredHemisphereIsRebuiltWithoutFolds) {
  Problem p = generated("ellipsoid", 3000, 30);
  Result<SpherePoints> clean = foldFreeMap(p.surfels, p.graph, p.refs, p.scale, {});
  ASSERT_TRUE(clean.ok());
  SpherePoints folded = *clean;
  for (auto& x : folded)
    if (x.z() > 0.0) x.z() = -x.z();  // the upper half mirrored onto the lower
  FoldFreeReport report;
  Result<SpherePoints> repaired = foldFreeMap(p.surfels, p.graph, p.refs, p.scale, folded, {}, &report);
  ASSERT_TRUE(repaired.ok());
  EXPECT_GT(report.folded_before, 0.3);
  EXPECT_EQ(foldedFraction(p.surfels, p.graph, *repaired), 0.0);
  EXPECT_EQ(report.folded_after, 0.0);
  EXPECT_TRUE(hasStep(report, "rebuilt-relaxed"));
  EXPECT_LT(maxUnitError(*repaired), 1e-12);
  EXPECT_LT(mappingError(p.graph, *repaired, p.scale).rms, mappingError(p.graph, folded, p.scale).rms);
}

TEST(FoldFree, AFoldFreeInputIsReturnedUnchanged) {
  Problem p = generated("blob", 2000, 20);
  Result<SpherePoints> clean = foldFreeMap(p.surfels, p.graph, p.refs, p.scale, {});
  ASSERT_TRUE(clean.ok());
  ASSERT_EQ(foldedFraction(p.surfels, p.graph, *clean), 0.0);
  FoldFreeReport report;
  Result<SpherePoints> again = foldFreeMap(p.surfels, p.graph, p.refs, p.scale, *clean, {}, &report);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(*again, *clean);
  EXPECT_EQ(report.folded_before, 0.0);
  // A global mirror is no fold, and is kept.
  SpherePoints mirrored = *clean;
  for (auto& x : mirrored) x.y() = -x.y();
  Result<SpherePoints> kept = foldFreeMap(p.surfels, p.graph, p.refs, p.scale, mirrored);
  ASSERT_TRUE(kept.ok());
  EXPECT_EQ(*kept, mirrored);
}

// The scale that minimises the relative error of the reference rows for the map `x`.
double relativeFitScale(const ReferenceSet& refs, const SpherePoints& x) {
  double sum = 0.0, sum_squares = 0.0;
  for (std::size_t t = 0; t < refs.indices.size(); ++t)
    for (std::size_t j = 0; j < x.size(); ++j) {
      const double g = refs.row(t)[j];
      if (!(g > 0.0)) continue;
      const Eigen::Vector3d& a = x[refs.indices[t]];
      const double ratio = std::atan2(a.cross(x[j]).norm(), a.dot(x[j])) / g;
      sum += ratio;
      sum_squares += ratio * ratio;
    }
  return sum / sum_squares;
}

TEST(FoldFree, RefitScaleFindsTheScaleOfTheUnitSphereFromAWrongStart) {
  // On the unit sphere the graph distances are the arcs (up to the graph's zig-zag): the scale
  // that fits the identity map is about 1. Started 25 % off, the refit comes back to it.
  Problem p = makeProblem(analyticSurfels(AnalyticShape::kSphere, Sampling::kRandom, 3), 30);
  const double identity_scale = relativeFitScale(p.refs, p.surfels.position);
  ASSERT_NEAR(identity_scale, 1.0, 0.05);
  const double wrong = 1.25 * identity_scale;
  FoldFreeReport plain_report, refit_report;
  Result<SpherePoints> plain = foldFreeMap(p.surfels, p.graph, p.refs, wrong, {}, {}, &plain_report);
  ASSERT_TRUE(plain.ok()) << plain.status().toString();
  EXPECT_EQ(plain_report.scale, wrong);
  EXPECT_FALSE(hasStep(plain_report, "rescaled-relaxed"));
  FoldFreeOptions options;
  options.refit_scale = true;
  Result<SpherePoints> refit = foldFreeMap(p.surfels, p.graph, p.refs, wrong, {}, options, &refit_report);
  ASSERT_TRUE(refit.ok()) << refit.status().toString();
  EXPECT_TRUE(hasStep(refit_report, "rescaled-relaxed"));
  EXPECT_NEAR(refit_report.scale, identity_scale, 0.02 * identity_scale);
  EXPECT_EQ(foldedFraction(p.surfels, p.graph, *refit), 0.0);
  const double plain_error = mappingError(p.graph, *plain, wrong).rms;
  const double refit_error = mappingError(p.graph, *refit, refit_report.scale).rms;
  EXPECT_LT(refit_error, 0.03);
  EXPECT_LT(refit_error, 0.5 * plain_error);
  // A given fold-free map is relaxed as a whole and rescaled too (without the option it is
  // returned unchanged: AFoldFreeInputIsReturnedUnchanged).
  FoldFreeReport given_report;
  Result<SpherePoints> given = foldFreeMap(p.surfels, p.graph, p.refs, wrong, *plain, options, &given_report);
  ASSERT_TRUE(given.ok()) << given.status().toString();
  EXPECT_TRUE(hasStep(given_report, "relaxed"));
  EXPECT_NEAR(given_report.scale, identity_scale, 0.02 * identity_scale);
  EXPECT_LT(mappingError(p.graph, *given, given_report.scale).rms, 0.5 * plain_error);
}

TEST(FoldFree, BunnyHasNoFoldedSurfels) {
  const std::string path = std::string(SURFELWAVE_SHARED_DATA) + "/bunny/bunny.off";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "no shared data at " << path;
  Result<SurfelSet> surfels = loadSurfels(path);
  ASSERT_TRUE(surfels.ok()) << surfels.status().toString();
  Problem p = makeProblem(std::move(*surfels), 30);
  FoldFreeReport report;
  Result<SpherePoints> map = foldFreeMap(p.surfels, p.graph, p.refs, p.scale, {}, {}, &report);
  ASSERT_TRUE(map.ok()) << map.status().toString();
  EXPECT_EQ(foldedFraction(p.surfels, p.graph, *map), 0.0);
  EXPECT_LT(maxUnitError(*map), 1e-12);
  // The smoothing removes much of the relaxed map's roughness.
  SpherePoints smooth = *map;
  smoothSphereMap(p.surfels, p.graph, MappingOptions{}.smoothing_sweeps, smooth);
  EXPECT_EQ(foldedFraction(p.surfels, p.graph, smooth), 0.0);
  EXPECT_LT(roughness(p, smooth), 0.7 * roughness(p, *map)) << roughness(p, smooth) << " " << roughness(p, *map);
  // The paper's method folds 27–46 % of the bunny at this scale (ALGORITHMS.md §4.3b) and
  // reaches 0.25–0.37; the fold-free map stays close.
  EXPECT_LT(mappingError(p.graph, *map, p.scale).rms, 0.4);
}

TEST(FoldFree, SameResultWithOneAndTwoThreads) {
  // Large enough that the parallel loops run (from 16384 surfels; this takes the subset path,
  // from 20000, whose last steps run on all surfels), with few Newton steps to stay quick.
  for (std::size_t count : {20500u}) {
    Problem p = generated("blob", count, 16);
    FoldFreeOptions options;
    options.max_iterations = 10;
    const int threads = omp_get_max_threads();
    omp_set_num_threads(1);
    Result<SpherePoints> one = foldFreeMap(p.surfels, p.graph, p.refs, p.scale, {}, options);
    omp_set_num_threads(2);
    Result<SpherePoints> two = foldFreeMap(p.surfels, p.graph, p.refs, p.scale, {}, options);
    omp_set_num_threads(threads);
    ASSERT_TRUE(one.ok());
    ASSERT_TRUE(two.ok());
    ASSERT_EQ(one->size(), two->size());
    for (std::size_t i = 0; i < one->size(); ++i) ASSERT_EQ((*one)[i], (*two)[i]) << count << " " << i;
    EXPECT_EQ(foldedFraction(p.surfels, p.graph, *one), 0.0) << count;
  }
}

TEST(FoldFree, RejectsInconsistentInput) {
  Problem p = generated("sphere", 500, 5);
  SurfelSet no_normals = p.surfels;
  no_normals.normal.clear();
  EXPECT_EQ(foldFreeMap(no_normals, p.graph, p.refs, p.scale, {}).status().code(), ErrorCode::kInvalidArgument);
  EXPECT_EQ(foldFreeMap(p.surfels, p.graph, p.refs, 0.0, {}).status().code(), ErrorCode::kInvalidArgument);
  EXPECT_EQ(foldFreeMap(p.surfels, p.graph, p.refs, p.scale, SpherePoints(3)).status().code(),
            ErrorCode::kInvalidArgument);
  SpherePoints zero(p.surfels.size(), Eigen::Vector3d::Zero());
  EXPECT_EQ(foldFreeMap(p.surfels, p.graph, p.refs, p.scale, zero).status().code(), ErrorCode::kInvalidArgument);
}

}  // namespace
}  // namespace surfelwave
