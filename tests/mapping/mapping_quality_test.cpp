#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>

#include "prep/analytic_samples.h"
#include "surfelwave/generate.h"
#include "surfelwave/mapping.h"

namespace surfelwave {
namespace {

SurfelSet planeGrid(int side) {
  SurfelSet s;
  for (int y = 0; y < side; ++y)
    for (int x = 0; x < side; ++x) {
      s.position.emplace_back(x, y, 0.0);
      s.normal.emplace_back(0, 0, 1);
      s.radius.push_back(0.75);
    }
  return s;
}

TEST(References, FarthestPointSamplingOnAGridPicksCornersAndKeepsTheRows) {
  const SurfelSet s = planeGrid(11);
  Result<SurfelGraph> g = buildSurfelGraph(s);
  ASSERT_TRUE(g.ok());
  Result<ReferenceSet> refs = selectReferences(*g, 4);
  ASSERT_TRUE(refs.ok());
  // From surfel 0 (corner (0,0)) the farthest is (10,10); from there (0,0); then the two other
  // corners, lowest index first.
  EXPECT_EQ(refs->indices, (std::vector<uint32_t>{120, 0, 10, 110}));
  ASSERT_EQ(refs->surfelCount(), s.size());
  DijkstraSolver solver(*g);
  for (std::size_t t = 0; t < 4; ++t) {
    std::span<const double> d = solver.run(refs->indices[t]);
    for (std::size_t i = 0; i < s.size(); ++i) ASSERT_EQ(refs->row(t)[i], static_cast<float>(d[i]));
  }
  EXPECT_FALSE(selectReferences(*g, 0).ok());
  EXPECT_FALSE(selectReferences(*g, 122).ok());
}

// With positions and two threads most runs go two at a time (a guess at the next reference
// beside each); the references and rows are the plain sequence's, bit for bit, on one thread too.
TEST(References, RunsBesideAGuessGiveThePlainSequence) {
  Result<Mesh> mesh = generateMesh("blob", 64);
  ASSERT_TRUE(mesh.ok());
  Result<SurfelSet> s = surfelize(*mesh, {.count = 3000, .seed = 3});
  ASSERT_TRUE(s.ok());
  Result<SurfelGraph> g = buildSurfelGraph(*s);
  ASSERT_TRUE(g.ok());
  Result<ReferenceSet> plain = selectReferences(*g, 40);
  ASSERT_TRUE(plain.ok());
  EXPECT_EQ(plain->guessed, 0u);
  const int threads = omp_get_max_threads();
  for (int t : {2, 1}) {
    omp_set_num_threads(t);
    Result<ReferenceSet> guessed = selectReferences(*g, 40, s->position);
    ASSERT_TRUE(guessed.ok());
    EXPECT_EQ(guessed->indices, plain->indices) << t;
    EXPECT_TRUE(guessed->distances == plain->distances) << t;
    if (t == 1) EXPECT_EQ(guessed->guessed, 0u);
    if (t == 2) EXPECT_GT(guessed->guessed, 10u);
  }
  omp_set_num_threads(threads);
  EXPECT_FALSE(selectReferences(*g, 40, std::span(s->position).first(10)).ok());
}

TEST(MappingError, IdentityMapOfTheSphereShowsOnlyTheGraphError) {
  const SurfelSet s = analyticSurfels(AnalyticShape::kSphere, Sampling::kRegular);
  Result<SurfelGraph> g = buildSurfelGraph(s);
  ASSERT_TRUE(g.ok());
  const MappingError exact = mappingError(*g, s.position, 1.0);
  ASSERT_EQ(exact.per_surfel.size(), s.size());
  EXPECT_GT(exact.rms, 0.001);  // graph geodesics zig-zag a little
  EXPECT_LT(exact.rms, 0.02);
  // Halving δ (scale 2) doubles every relative error to about 1.
  const MappingError stretched = mappingError(*g, s.position, 2.0);
  EXPECT_NEAR(stretched.rms, 1.0, 0.05);
  // Same samples, same answer.
  EXPECT_EQ(mappingError(*g, s.position, 1.0).per_surfel, exact.per_surfel);
}

TEST(MappingError, TheRmsIsBitIdenticalOnOneAndTwoThreads) {
  const SurfelSet s = analyticSurfels(AnalyticShape::kSphere, Sampling::kRegular);
  Result<SurfelGraph> g = buildSurfelGraph(s);
  ASSERT_TRUE(g.ok());
  SpherePoints squashed = s.position;  // a map with some error, so that the sum has many terms
  for (Eigen::Vector3d& p : squashed) p = Eigen::Vector3d(p.x(), p.y(), 0.5 * p.z()).normalized();
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  const MappingError one = mappingError(*g, squashed, 1.0);
  omp_set_num_threads(2);
  const MappingError two = mappingError(*g, squashed, 1.0);
  omp_set_num_threads(threads);
  EXPECT_GT(one.rms, 0.01);
  EXPECT_EQ(one.rms, two.rms);
  EXPECT_EQ(one.per_surfel, two.per_surfel);
}

TEST(FoldedFraction, ZeroForTheIdentityAndAGlobalMirrorTheCapForAFoldedCap) {
  const SurfelSet s = analyticSurfels(AnalyticShape::kSphere, Sampling::kRandom, 2);
  Result<SurfelGraph> g = buildSurfelGraph(s);
  ASSERT_TRUE(g.ok());
  EXPECT_EQ(foldedFraction(s, *g, s.position), 0.0);
  SpherePoints mirrored = s.position, half = s.position;
  for (auto& p : mirrored) p.x() = -p.x();
  EXPECT_EQ(foldedFraction(s, *g, mirrored), 0.0);
  // A continuous fold: the cap below z = -0.4 is reflected in that plane, onto the band above it.
  std::size_t lower = 0;
  for (auto& p : half)
    if (p.z() < -0.4) {
      p.z() = -0.8 - p.z();
      p.normalize();
      ++lower;
    }
  std::vector<uint8_t> mask;
  const double f = foldedFraction(s, *g, half, &mask);
  EXPECT_NEAR(f, static_cast<double>(lower) / static_cast<double>(s.size()), 0.02);
  EXPECT_NEAR(f, 0.3, 0.03);  // the cap's share of the area: (1 - 0.4) / 2
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s.position[i].z() < -0.5) {
      EXPECT_EQ(mask[i], 1) << i;
    } else if (s.position[i].z() > -0.3) {
      EXPECT_EQ(mask[i], 0) << i;
    }
  }
}

}  // namespace
}  // namespace surfelwave
