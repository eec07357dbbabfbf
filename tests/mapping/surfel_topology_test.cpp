#include <gtest/gtest.h>

#include <omp.h>

#include <random>

#include "prep/analytic_samples.h"
#include "surfelwave/generate.h"
#include "surfelwave/mapping.h"
#include "surfelized_shape.h"

namespace surfelwave {
namespace {

SurfelTopology topologyOf(const SurfelSet& s) {
  Result<SurfelGraph> g = buildSurfelGraph(s);
  EXPECT_TRUE(g.ok());
  return g.ok() ? surfelTopology(s, *g) : SurfelTopology{};
}

TEST(SurfelTopology, ARegularGridTriangulatesWholeThroughItsCoCircularSquares) {
  // Every square of the 50 × 50 grid has four co-circular corners: the tie-break makes all four
  // pick the same diagonal, so the grid is one disk of 2 · 49² triangles.
  const SurfelSet s = analyticSurfels(AnalyticShape::kPlane, Sampling::kRegular);
  const SurfelTopology t = topologyOf(s);
  EXPECT_EQ(t.triangles, 2u * 49u * 49u);
  EXPECT_EQ(t.pieces, 1u);
  EXPECT_EQ(t.split_surfels, 0u);
  EXPECT_EQ(t.largest_piece.euler, 1);
  EXPECT_EQ(t.largest_piece.boundary_loops, 1u);
  EXPECT_EQ(t.largest_piece.genus, 0);
  EXPECT_EQ(t.coverage, 1.0);
}

TEST(SurfelTopology, SpheresAndAnOpenCylinderAreGenusZero) {
  for (Sampling sampling : {Sampling::kRegular, Sampling::kRandom}) {
    const SurfelTopology sphere = topologyOf(analyticSurfels(AnalyticShape::kSphere, sampling));
    EXPECT_EQ(sphere.largest_piece.genus, 0);
    EXPECT_EQ(sphere.largest_piece.euler + std::ptrdiff_t(sphere.largest_piece.boundary_loops), 2);
    EXPECT_GT(sphere.coverage, 0.99);
    const SurfelTopology cylinder = topologyOf(analyticSurfels(AnalyticShape::kCylinder, sampling));
    EXPECT_EQ(cylinder.largest_piece.genus, 0);
    EXPECT_GE(cylinder.largest_piece.boundary_loops, 2u);  // the two rims, and any holes
    EXPECT_GT(cylinder.coverage, 0.99);
  }
  // The regular sphere's stars agree everywhere: a closed surface, χ = 2.
  const SurfelTopology regular = topologyOf(analyticSurfels(AnalyticShape::kSphere, Sampling::kRegular));
  EXPECT_EQ(regular.largest_piece.euler, 2);
  EXPECT_EQ(regular.largest_piece.boundary_loops, 0u);
}

TEST(SurfelTopology, ATorusIsGenusOneAndTwoSpheresAreTwoPieces) {
  const SurfelTopology torus = topologyOf(surfelizedShape("torus", 8000));
  EXPECT_EQ(torus.largest_piece.genus, 1);
  EXPECT_EQ(torus.largest_piece.euler + std::ptrdiff_t(torus.largest_piece.boundary_loops), 0);
  EXPECT_GT(torus.coverage, 0.99);
  for (const char* shape : {"sphere", "ellipsoid", "blob"})
    EXPECT_EQ(topologyOf(surfelizedShape(shape, 8000)).largest_piece.genus, 0) << shape;
  const SurfelTopology two = topologyOf(surfelizedShape("two-spheres", 8000));
  EXPECT_GE(two.pieces, 2u);
  EXPECT_EQ(two.largest_piece.genus, 0);
  EXPECT_LT(two.coverage, 0.75);  // the larger sphere's share of the surfels, not the whole
}

TEST(SurfelTopology, NoiseOpensHolesButLeavesTheGenus) {
  for (const char* shape : {"sphere", "torus"}) {
    SurfelSet s = surfelizedShape(shape, 8000);
    std::mt19937_64 random(7);
    std::normal_distribution<double> noise(0.0, 0.15);
    for (std::size_t i = 0; i < s.size(); ++i) s.position[i] += noise(random) * s.radius[i] * s.normal[i];
    const SurfelTopology t = topologyOf(s);
    EXPECT_EQ(t.largest_piece.genus, std::string(shape) == "torus" ? 1 : 0) << shape;
    EXPECT_GT(t.coverage, 0.98) << shape;
  }
}

TEST(SurfelTopology, ATriangulationOfFewOfTheSurfelsIsNotTrusted) {
  // Surfels whose normals lie in their sheet's plane: no neighbour projects apart on the tangent
  // planes consistently, and what is left is not evidence.
  SurfelSet s = analyticSurfels(AnalyticShape::kPlane, Sampling::kRandom);
  for (Eigen::Vector3d& n : s.normal) n = Eigen::Vector3d(1, 0, 0);
  const SurfelTopology t = topologyOf(s);
  EXPECT_FALSE(t.trusted());
  EXPECT_NE(describeSurfelTopology(t).find("no genus that can be trusted"), std::string::npos) << describeSurfelTopology(t);
  const SurfelTopology good = topologyOf(analyticSurfels(AnalyticShape::kPlane, Sampling::kRandom));
  EXPECT_TRUE(good.trusted());
  EXPECT_EQ(describeSurfelTopology(good).rfind("genus 0 (Euler characteristic ", 0), 0u) << describeSurfelTopology(good);
}

TEST(SurfelTopology, TheMapComputesItAsAStepOrOnlyWhereTheMapStaysFolded) {
  const SurfelSet s = surfelizedShape("ellipsoid", 3000);
  MappingOptions options;
  options.references = 20;
  MappingReport with, without;
  ASSERT_TRUE(mapToSphere(s, options, &with).ok());
  options.topology = false;
  ASSERT_TRUE(mapToSphere(s, options, &without).ok());
  EXPECT_EQ(with.topology.largest_piece.genus, 0);
  EXPECT_GT(with.topology.triangles, 0u);
  EXPECT_EQ(with.steps[1].stage, "topology");
  EXPECT_EQ(without.folded_fraction, 0.0);
  EXPECT_EQ(without.topology.triangles, 0u);  // fold-free: not needed
  for (const StageTime& step : without.steps) EXPECT_NE(step.stage, "topology");
  // A torus stays folded: the evidence is there without the step.
  MappingReport torus;
  ASSERT_TRUE(mapToSphere(surfelizedShape("torus", 3000), options, &torus).ok());
  EXPECT_GT(torus.folded_fraction, 0.0);
  EXPECT_EQ(torus.topology.largest_piece.genus, 1);
}

TEST(SurfelTopology, TheSameOnOneAndTwoThreads) {
  const SurfelSet s = surfelizedShape("torus", 8000);
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  const SurfelTopology one = topologyOf(s);
  omp_set_num_threads(2);
  const SurfelTopology two = topologyOf(s);
  omp_set_num_threads(threads);
  EXPECT_EQ(one.triangles, two.triangles);
  EXPECT_EQ(one.split_surfels, two.split_surfels);
  EXPECT_EQ(one.largest_piece.euler, two.largest_piece.euler);
  EXPECT_EQ(one.largest_piece.boundary_loops, two.largest_piece.boundary_loops);
}

}  // namespace
}  // namespace surfelwave
