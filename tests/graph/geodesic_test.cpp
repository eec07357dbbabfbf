#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <iterator>
#include <numbers>

#include "prep/analytic_samples.h"
#include "surfelwave/geodesic.h"
#include "util/random.h"

namespace surfelwave {
namespace {

SurfelSet grid(int nx, int ny, double spacing, double radius) {
  SurfelSet s;
  for (int y = 0; y < ny; ++y)
    for (int x = 0; x < nx; ++x) {
      s.position.emplace_back(x * spacing, y * spacing, 0.0);
      s.normal.emplace_back(0, 0, 1);
      s.radius.push_back(radius);
    }
  return s;
}

double rms(const SurfelSet& s, AnalyticShape shape, const std::function<std::span<const double>(uint32_t)>& solve) {
  double sum = 0;
  std::size_t count = 0;
  for (int k = 0; k < 5; ++k) {
    const uint32_t source = static_cast<uint32_t>(uniformAt(77, k) * static_cast<double>(s.size()));
    std::span<const double> d = solve(source);
    for (std::size_t j = 0; j < s.size(); ++j) {
      const double exact = analyticGeodesic(shape, s.position[source], s.position[j]);
      if (exact <= 1e-12) continue;
      sum += std::pow((d[j] - exact) / exact, 2);
      ++count;
    }
  }
  return std::sqrt(sum / static_cast<double>(count));
}

TEST(SurfelGraph, GridEdgesFollowTheSpheresOfInfluence) {
  // Spacing 1: radius 0.5 joins the 4-neighbours only (12 edges on 3×3); radius 0.75 adds the
  // diagonals (√2 ≤ 1.5), 20 edges; every weight is the Euclidean length.
  SurfelGraphReport report;
  Result<SurfelGraph> four = buildSurfelGraph(grid(3, 3, 1.0, 0.5), {}, &report);
  ASSERT_TRUE(four.ok());
  EXPECT_EQ(four->edgeCount(), 12u);
  EXPECT_EQ(report.components, 1u);
  Result<SurfelGraph> eight = buildSurfelGraph(grid(3, 3, 1.0, 0.75));
  ASSERT_TRUE(eight.ok());
  EXPECT_EQ(eight->edgeCount(), 20u);
  for (uint32_t i = 0; i < 9; ++i)
    for (uint32_t k = eight->offsets[i]; k < eight->offsets[i + 1]; ++k) {
      const uint32_t j = eight->targets[k];
      const double expected = std::hypot(double(i % 3) - double(j % 3), double(i / 3) - double(j / 3));
      EXPECT_DOUBLE_EQ(eight->weights[k], expected);
      if (k > eight->offsets[i]) {
        EXPECT_LT(eight->targets[k - 1], j);  // rows sorted
      }
    }
}

TEST(SurfelGraph, OppositeNormalsArePrunedAcrossAThinSheet) {
  SurfelSet top = grid(4, 4, 1.0, 0.75), bottom = grid(4, 4, 1.0, 0.75);
  SurfelSet both = top;
  for (std::size_t i = 0; i < bottom.size(); ++i) {
    both.position.push_back(bottom.position[i] + Eigen::Vector3d(0, 0, 0.1));
    both.normal.emplace_back(0, 0, -1);
    both.radius.push_back(0.75);
  }
  SurfelGraphReport report;
  SurfelGraphOptions options;
  options.components = ComponentPolicy::kError;
  Result<SurfelGraph> g = buildSurfelGraph(both, options, &report);
  ASSERT_FALSE(g.ok());
  EXPECT_EQ(g.status().code(), ErrorCode::kDisconnected);
  EXPECT_NE(g.status().message().find("2 pieces"), std::string::npos) << g.status().message();
}

TEST(SurfelGraph, TwoPiecesAreReportedAndBridged) {
  SurfelSet a = grid(5, 5, 1.0, 0.5);
  SurfelSet b = grid(3, 3, 1.0, 0.5);
  for (std::size_t i = 0; i < b.size(); ++i) {
    a.position.push_back(b.position[i] + Eigen::Vector3d(10, 0, 0));
    a.normal.push_back(b.normal[i]);
    a.radius.push_back(0.5);
  }
  SurfelGraphReport report;
  Result<SurfelGraph> g = buildSurfelGraph(a, {}, &report);
  ASSERT_TRUE(g.ok());
  EXPECT_EQ(report.components, 2u);
  EXPECT_EQ(report.component_sizes, (std::vector<std::size_t>{25, 9}));
  EXPECT_EQ(report.bridges, 1u);
  std::size_t count = 0;
  componentLabels(*g, &count);
  EXPECT_EQ(count, 1u);
  // The bridge is the shortest segment between the pieces: (4, y) to (10, y), length 6.
  DijkstraSolver solver(*g);
  std::span<const double> d = solver.run(4);  // (4, 0)
  EXPECT_DOUBLE_EQ(d[25], 6.0);               // (10, 0)
}

TEST(SurfelGraph, SameGraphWhateverTheThreadCount) {
  const SurfelSet s = analyticSurfels(AnalyticShape::kSphere, Sampling::kRandom, 3);
  omp_set_num_threads(1);
  Result<SurfelGraph> one = buildSurfelGraph(s);
  omp_set_num_threads(2);
  Result<SurfelGraph> two = buildSurfelGraph(s);
  ASSERT_TRUE(one.ok() && two.ok());
  EXPECT_EQ(one->offsets, two->offsets);
  EXPECT_EQ(one->targets, two->targets);
  EXPECT_EQ(one->weights, two->weights);
}

// Large enough for the parallel build; radii from 0.5× to 2× the spacing, so that many pairs
// are found from one side only; a second piece, so that a bridge is added.
TEST(SurfelGraph, LargeGraphFollowsTheDefinitionWhateverTheThreadCount) {
  SurfelSet s;
  const std::size_t n = 24000;
  for (std::size_t i = 0; i < n; ++i) {
    const double z = 2.0 * uniformAt(11, i) - 1.0, phi = 2.0 * std::numbers::pi * uniformAt(12, i);
    const double rho = std::sqrt(1.0 - z * z);
    Eigen::Vector3d p(rho * std::cos(phi), rho * std::sin(phi), z);
    if (i % 8 == 0) p = -p;  // some normals point inward: pruned edges
    const bool second_piece = i >= n - 2000;
    s.position.push_back(second_piece ? Eigen::Vector3d(0.2 * p + Eigen::Vector3d(3, 0, 0)) : p);
    s.normal.push_back(i % 8 == 0 ? Eigen::Vector3d(-p) : p);
    s.radius.push_back((second_piece ? 0.2 : 1.0) * 0.02 * (0.5 + 1.5 * uniformAt(13, i)));
  }
  omp_set_num_threads(1);
  SurfelGraphReport report_one;
  Result<SurfelGraph> one = buildSurfelGraph(s, {}, &report_one);
  omp_set_num_threads(2);
  SurfelGraphReport report_two;
  Result<SurfelGraph> two = buildSurfelGraph(s, {}, &report_two);
  ASSERT_TRUE(one.ok() && two.ok());
  EXPECT_EQ(one->offsets, two->offsets);
  EXPECT_EQ(one->targets, two->targets);
  EXPECT_EQ(one->weights, two->weights);
  EXPECT_EQ(report_one.pruned_by_normal, report_two.pruned_by_normal);
  EXPECT_GT(report_one.pruned_by_normal, 0u);
  EXPECT_GE(report_one.components, 2u);
  EXPECT_EQ(report_one.bridges, report_one.components - 1);

  // Rows of sampled surfels against the definition, by brute force: the bridges are the only
  // entries outside it.
  const double cos_limit = std::cos(95.0 * std::numbers::pi / 180.0);
  std::size_t outside = 0;
  for (std::size_t k = 0; k < 300; ++k) {
    const uint32_t i = static_cast<uint32_t>(uniformAt(14, k) * static_cast<double>(n));
    std::vector<uint32_t> expected;
    for (uint32_t j = 0; j < n; ++j) {
      const double reach = s.radius[i] + s.radius[j];
      if (j != i && (s.position[i] - s.position[j]).squaredNorm() <= reach * reach &&
          s.normal[i].dot(s.normal[j]) > cos_limit)
        expected.push_back(j);
    }
    std::span<const uint32_t> row = one->neighbours(i);
    ASSERT_TRUE(std::is_sorted(row.begin(), row.end()));
    std::vector<uint32_t> extra;
    std::set_difference(row.begin(), row.end(), expected.begin(), expected.end(), std::back_inserter(extra));
    outside += extra.size();
    std::vector<uint32_t> missing;
    std::set_difference(expected.begin(), expected.end(), row.begin(), row.end(), std::back_inserter(missing));
    EXPECT_TRUE(missing.empty()) << "surfel " << i << " misses " << missing.size() << " neighbours";
    for (uint32_t k2 = one->offsets[i]; k2 < one->offsets[i + 1]; ++k2)
      EXPECT_EQ(one->weights[k2], (s.position[i] - s.position[one->targets[k2]]).norm());
  }
  EXPECT_LE(outside, 2 * report_one.bridges);
}

TEST(SurfelGraph, RefusesSurfelsWithoutRadii) {
  SurfelSet s = grid(2, 2, 1.0, 1.0);
  s.radius.clear();
  Result<SurfelGraph> g = buildSurfelGraph(s);
  ASSERT_FALSE(g.ok());
  EXPECT_EQ(g.status().code(), ErrorCode::kMissingProperty);
}

TEST(Dijkstra, HeapRadixHeapAndBucketsAgreeAndPathsAreChainsOfEdges) {
  const SurfelSet s = analyticSurfels(AnalyticShape::kCylinder, Sampling::kRandom, 5);
  Result<SurfelGraph> g = buildSurfelGraph(s);
  ASSERT_TRUE(g.ok());
  DijkstraSolver heap(*g, QueueKind::kBinaryHeap), radix(*g, QueueKind::kRadixHeap), buckets(*g, QueueKind::kBuckets);
  for (uint32_t source : {0u, 17u, 4000u}) {
    std::span<const double> a = heap.run(source);
    std::span<const double> b = radix.run(source);
    std::span<const double> c = buckets.run(source);
    for (std::size_t i = 0; i < s.size(); ++i) ASSERT_EQ(a[i], b[i]) << i;
    for (std::size_t i = 0; i < s.size(); ++i) ASSERT_EQ(a[i], c[i]) << i;
    for (const DijkstraSolver* solver : {&radix, &buckets}) {
      for (uint32_t target : {1u, 2500u, 5001u}) {
        const std::vector<uint32_t> path = solver->pathTo(target);
        ASSERT_GE(path.size(), 2u);
        EXPECT_EQ(path.front(), source);
        EXPECT_EQ(path.back(), target);
        double length = 0;
        for (std::size_t k = 1; k < path.size(); ++k) {
          bool edge = false;
          for (uint32_t e = g->offsets[path[k - 1]]; e < g->offsets[path[k - 1] + 1]; ++e)
            if (g->targets[e] == path[k]) {
              length += g->weights[e];
              edge = true;
            }
          ASSERT_TRUE(edge) << "consecutive path vertices must share a graph edge";
        }
        EXPECT_DOUBLE_EQ(length, a[target]);
      }
    }
  }
}

// Edge lengths spanning 10^4 (beyond the bucket ring) and a zero-length edge (two surfels at one
// point): the bucket queue is not used, and the distances are still the heap's.
TEST(Dijkstra, BucketsFallBackWhenEdgeLengthsSpanTooMuch) {
  SurfelSet s = grid(12, 12, 1.0, 0.75);
  s.position[5] = s.position[4] + Eigen::Vector3d(1e-4, 0, 0);
  s.position.push_back(s.position[20]);
  s.normal.emplace_back(0, 0, 1);
  s.radius.push_back(0.75);
  Result<SurfelGraph> g = buildSurfelGraph(s);
  ASSERT_TRUE(g.ok());
  DijkstraSolver heap(*g, QueueKind::kBinaryHeap), buckets(*g, QueueKind::kBuckets);
  for (uint32_t source : {0u, 5u, 144u}) {
    std::span<const double> a = heap.run(source);
    std::span<const double> b = buckets.run(source);
    for (std::size_t i = 0; i < s.size(); ++i) ASSERT_EQ(a[i], b[i]) << i;
  }
}

TEST(Dijkstra, ParallelRowsEqualSerialRunsBitForBit) {
  const SurfelSet s = analyticSurfels(AnalyticShape::kSphere, Sampling::kRandom, 9);
  Result<SurfelGraph> g = buildSurfelGraph(s);
  ASSERT_TRUE(g.ok());
  const std::vector<uint32_t> sources = {3, 99, 1000, 2047, 4000, 12};
  omp_set_num_threads(2);
  const std::vector<float> rows = distanceRows(*g, sources);
  DijkstraSolver serial(*g);
  for (std::size_t r = 0; r < sources.size(); ++r) {
    std::span<const double> d = serial.run(sources[r]);
    for (std::size_t i = 0; i < s.size(); ++i) ASSERT_EQ(rows[r * s.size() + i], static_cast<float>(d[i]));
  }
}

TEST(Geodesic, GraphBeatsThePapersTableOneAndRefinedIsBelowOnePercent) {
  const double paper[] = {0.0584, 0.0148, 0.0593};
  for (AnalyticShape shape : {AnalyticShape::kPlane, AnalyticShape::kSphere, AnalyticShape::kCylinder}) {
    for (Sampling sampling : {Sampling::kRegular, Sampling::kRandom}) {
      const SurfelSet s = analyticSurfels(shape, sampling);
      Result<SurfelGraph> g = buildSurfelGraph(s);
      ASSERT_TRUE(g.ok());
      DijkstraSolver graph(*g);
      RefinedGeodesicSolver refined(s, *g);
      const double e_graph = rms(s, shape, [&](uint32_t src) { return graph.run(src); });
      const double e_refined = rms(s, shape, [&](uint32_t src) { return refined.run(src); });
      EXPECT_LT(e_graph, paper[static_cast<int>(shape)]) << analyticShapeName(shape);
      EXPECT_LT(e_refined, 0.01) << analyticShapeName(shape);
      EXPECT_LT(e_refined, 0.5 * e_graph) << analyticShapeName(shape);
      // Exact on a plane but for the bucket queue, which takes the keys of one bucket (one
      // shortest edge wide) in any order: a corner can count as known before a triangle update
      // of the same bucket has lowered it (measured 4.1e-5).
      if (shape == AnalyticShape::kPlane && sampling == Sampling::kRegular) {
        EXPECT_LT(e_refined, 1e-4);
      }
    }
  }
}

// A surfel 1e-6 from another makes the edge lengths span more than the buckets hold (4093×): the
// refined solver then runs on the radix heap, as accurate as with the buckets.
TEST(Geodesic, RefinedFallsBackToTheRadixHeapWhenEdgeLengthsSpanTooMuch) {
  SurfelSet s = analyticSurfels(AnalyticShape::kPlane, Sampling::kRandom);
  s.position.push_back(s.position[7] + Eigen::Vector3d(1e-6, 0.0, 0.0));
  s.normal.push_back(s.normal[7]);
  s.radius.push_back(s.radius[7]);
  Result<SurfelGraph> g = buildSurfelGraph(s);
  ASSERT_TRUE(g.ok());
  const auto [shortest, longest] = std::minmax_element(g->weights.begin(), g->weights.end());
  ASSERT_GT(*longest / *shortest, 4096.0);
  RefinedGeodesicSolver refined(s, *g);
  const double e_refined = rms(s, AnalyticShape::kPlane, [&](uint32_t src) { return refined.run(src); });
  EXPECT_LT(e_refined, 0.01);
  EXPECT_NEAR(refined.run(7)[s.size() - 1], 1e-6, 1e-12);
}

// A run reuses the scratch of the last (the batch, its open edges and triangle jobs, grown to the
// largest batch so far): a run after runs from elsewhere gives the same bits as the first.
TEST(Geodesic, RefinedRunsDoNotDependOnTheRunsBefore) {
  const SurfelSet s = analyticSurfels(AnalyticShape::kCylinder, Sampling::kRandom, 5);
  Result<SurfelGraph> g = buildSurfelGraph(s);
  ASSERT_TRUE(g.ok());
  RefinedGeodesicSolver refined(s, *g);
  const std::span<const double> d = refined.run(17);
  const std::vector<double> first(d.begin(), d.end());
  refined.run(4000);
  refined.run(0);
  std::span<const double> again = refined.run(17);
  for (std::size_t i = 0; i < s.size(); ++i) ASSERT_EQ(std::bit_cast<uint64_t>(first[i]), std::bit_cast<uint64_t>(again[i])) << i;
  EXPECT_EQ(first[17], 0.0);
}

TEST(Geodesic, RefinedDistancesNeverGoBelowTheStraightLine) {
  const SurfelSet s = analyticSurfels(AnalyticShape::kPlane, Sampling::kRandom, 4);
  Result<SurfelGraph> g = buildSurfelGraph(s);
  ASSERT_TRUE(g.ok());
  RefinedGeodesicSolver refined(s, *g);
  std::span<const double> d = refined.run(100);
  // The solver keeps edge lengths and unfolded triangles in float: 1e-6 covers their rounding.
  for (std::size_t j = 0; j < s.size(); ++j) EXPECT_GE(d[j], (s.position[j] - s.position[100]).norm() * (1 - 1e-6));
}

TEST(Geodesic, StraightenedPathOnTheSphereIsCloseToTheGreatCircle) {
  const SurfelSet s = analyticSurfels(AnalyticShape::kSphere, Sampling::kRegular);
  Result<SurfelGraph> g = buildSurfelGraph(s);
  ASSERT_TRUE(g.ok());
  const uint32_t a = 0, b = 1;  // (1,0,0) and (-1,0,0): antipodal, exact length π
  const uint32_t c = 4;         // (0,0,1): a quarter circle from a
  for (uint32_t target : {b, c}) {
    Result<SurfacePath> plain = shortestPath(s, *g, a, target, false);
    Result<SurfacePath> refined = shortestPath(s, *g, a, target, true);
    ASSERT_TRUE(plain.ok() && refined.ok());
    DijkstraSolver solver(*g);
    EXPECT_NEAR(plain->length, solver.run(a)[target], 1e-12);
    const double exact = analyticGeodesic(AnalyticShape::kSphere, s.position[a], s.position[target]);
    EXPECT_LE(refined->length, plain->length);
    EXPECT_NEAR(refined->length, exact, 0.01 * exact);
    // Tangent-plane projection sits O(h²/R) inside a curved surface: here h ≈ 0.05.
    for (const auto& p : refined->points) EXPECT_NEAR(p.norm(), 1.0, 3e-3);
  }
}

}  // namespace
}  // namespace surfelwave
