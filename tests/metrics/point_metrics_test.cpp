// pc_error point metrics on hand-checkable inputs: identity, a 3-point example, planes moved along
// and across their normal, shifted colours, estimated normals, thread-count independence.
#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>

#include "surfelwave/metrics.h"
#include "util/random.h"

namespace surfelwave {
namespace {

// An n × n grid of spacing s in the plane z = 0, normals +z.
SurfelSet planeGrid(int n, double s) {
  SurfelSet set;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      set.position.emplace_back(i * s, j * s, 0.0);
      set.normal.emplace_back(0.0, 0.0, 1.0);
    }
  return set;
}

SurfelSet moved(SurfelSet set, const Eigen::Vector3d& t) {
  for (Eigen::Vector3d& p : set.position) p += t;
  return set;
}

TEST(PointMetrics, SetAgainstItselfIsZeroWithTheCappedPsnr) {
  SurfelSet set = planeGrid(20, 0.1);
  set.color.assign(set.size(), Eigen::Vector3f(0.2f, 0.4f, 0.6f));
  Result<PointMetrics> m = pointMetrics(set, set);
  ASSERT_TRUE(m.ok()) << m.status().toString();
  for (const DirectedPointMetrics* d : {&m->ref_to_test, &m->test_to_ref}) {
    EXPECT_EQ(d->d1_mse, 0.0);
    EXPECT_EQ(d->d2_mse, 0.0);
    EXPECT_EQ(d->hausdorff2, 0.0);
    EXPECT_EQ(d->y_mse, 0.0);
  }
  EXPECT_EQ(m->d1_psnr, kPsnrCap);
  EXPECT_EQ(m->d2_psnr, kPsnrCap);
  EXPECT_EQ(m->y_psnr, kPsnrCap);
  EXPECT_EQ(m->yuv_psnr, kPsnrCap);
  EXPECT_EQ(m->hausdorff, 0.0);
  EXPECT_DOUBLE_EQ(m->peak, std::sqrt(2.0) * 1.9);  // default: the reference's box diagonal
  EXPECT_TRUE(m->has_color);
  EXPECT_EQ(m->reference_normals, NormalSource::kGiven);
  EXPECT_EQ(m->test_normals, NormalSource::kTransferred);
}

// reference: (0,0,0) (1,0,0) (0,1,0); test: (0,0,0.5) (1.2,0,0) (0,1,0) (2,0,0); all normals +z.
// ref → test: nearest squared distances 0.25, 0.04, 0      → D1 0.29/3, D2 (0.25 + 0 + 0)/3
// test → ref: 0.25 (to the origin), 0.04, 0, 1 (to (1,0,0)) → D1 1.29/4, D2 0.25/4
TEST(PointMetrics, TinyExampleMatchesTheHandComputedMseAndPsnr) {
  SurfelSet ref, test;
  ref.position = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  test.position = {{0, 0, 0.5}, {1.2, 0, 0}, {0, 1, 0}, {2, 0, 0}};
  ref.normal.assign(3, Eigen::Vector3d::UnitZ());
  test.normal.assign(4, Eigen::Vector3d::UnitZ());

  Result<PointMetrics> m = pointMetrics(ref, test, {.peak = 2.0});
  ASSERT_TRUE(m.ok()) << m.status().toString();
  EXPECT_NEAR(m->ref_to_test.d1_mse, 0.29 / 3.0, 1e-15);
  EXPECT_NEAR(m->test_to_ref.d1_mse, 1.29 / 4.0, 1e-15);
  EXPECT_NEAR(m->ref_to_test.d2_mse, 0.25 / 3.0, 1e-15);
  EXPECT_NEAR(m->test_to_ref.d2_mse, 0.25 / 4.0, 1e-15);
  EXPECT_NEAR(m->ref_to_test.hausdorff2, 0.25, 1e-15);
  EXPECT_NEAR(m->test_to_ref.hausdorff2, 1.0, 1e-15);
  EXPECT_EQ(m->peak, 2.0);
  EXPECT_NEAR(m->d1_psnr, 15.706515, 1e-6);  // 10·log10(3·2² / 0.3225)
  EXPECT_NEAR(m->d2_psnr, 21.583625, 1e-6);  // 10·log10(3·2² / (0.25/3)) = 10·log10(144)
  // Each direction alone: 10·log10(12 / MSE); the symmetric value is the smaller.
  EXPECT_NEAR(m->d1_psnr_ref_to_test, 10.0 * std::log10(12.0 / (0.29 / 3.0)), 1e-12);  // 20.939045
  EXPECT_NEAR(m->d1_psnr_test_to_ref, 10.0 * std::log10(12.0 / (1.29 / 4.0)), 1e-12);  // 15.706515
  EXPECT_NEAR(m->d2_psnr_ref_to_test, 10.0 * std::log10(144.0), 1e-12);
  EXPECT_NEAR(m->d2_psnr_test_to_ref, 10.0 * std::log10(192.0), 1e-12);
  EXPECT_DOUBLE_EQ(m->d1_psnr, m->d1_psnr_test_to_ref);
  EXPECT_DOUBLE_EQ(m->d2_psnr, m->d2_psnr_ref_to_test);
  EXPECT_NEAR(m->hausdorff, 1.0, 1e-15);
  EXPECT_FALSE(m->has_color);
  EXPECT_TRUE(std::isnan(m->y_psnr));
  EXPECT_TRUE(std::isnan(m->yuv_psnr));
  EXPECT_TRUE(std::isnan(m->ref_to_test.y_mse));

  Result<PointMetrics> by_default = pointMetrics(ref, test);  // peak = sqrt(2), the reference's diagonal
  ASSERT_TRUE(by_default.ok());
  EXPECT_DOUBLE_EQ(by_default->peak, std::sqrt(2.0));
  EXPECT_NEAR(by_default->d1_psnr, 12.696215, 1e-6);  // 10·log10(3·2 / 0.3225)
}

TEST(PointMetrics, OffsetAlongTheNormalGivesTSquaredForD1AndD2) {
  const double t = 0.02;
  const SurfelSet ref = planeGrid(30, 0.1);
  const SurfelSet test = moved(ref, {0.0, 0.0, t});
  Result<PointMetrics> m = pointMetrics(ref, test, {.peak = 1.0});
  ASSERT_TRUE(m.ok());
  for (const DirectedPointMetrics* d : {&m->ref_to_test, &m->test_to_ref}) {
    EXPECT_NEAR(d->d1_mse, t * t, 1e-17);
    EXPECT_NEAR(d->d2_mse, t * t, 1e-17);
    EXPECT_NEAR(d->hausdorff2, t * t, 1e-17);
  }
  EXPECT_NEAR(m->d1_psnr, 10.0 * std::log10(3.0 / (t * t)), 1e-9);
  EXPECT_NEAR(m->d2_psnr, m->d1_psnr, 1e-9);
  EXPECT_NEAR(m->hausdorff, t, 1e-15);
}

TEST(PointMetrics, TangentialShiftOnADensePlaneHasNoD2) {
  const SurfelSet ref = planeGrid(40, 0.05);
  const SurfelSet test = moved(ref, {0.015, 0.005, 0.0});  // well under half the spacing
  Result<PointMetrics> m = pointMetrics(ref, test);
  ASSERT_TRUE(m.ok());
  const double d1 = 0.015 * 0.015 + 0.005 * 0.005;
  for (const DirectedPointMetrics* d : {&m->ref_to_test, &m->test_to_ref}) {
    EXPECT_NEAR(d->d1_mse, d1, 1e-15);
    EXPECT_EQ(d->d2_mse, 0.0);
  }
  EXPECT_LT(m->d1_psnr, 60.0);
  EXPECT_EQ(m->d2_psnr, kPsnrCap);
}

TEST(PointMetrics, ColourPsnrIsGivenBothWaysAndTheSymmetricOneIsTheWorse) {
  SurfelSet ref = planeGrid(10, 0.1);
  ref.color.resize(ref.size());
  for (std::size_t i = 0; i < ref.size(); ++i) ref.color[i] = Eigen::Vector3f::Constant(i % 2 ? 0.25f : 0.75f);
  // The test is every other reference point: each of its points finds itself, while half the
  // reference points find a neighbour of the other colour.
  SurfelSet test;
  for (std::size_t i = 0; i < ref.size(); i += 2) {
    test.position.push_back(ref.position[i]);
    test.normal.push_back(ref.normal[i]);
    test.color.push_back(ref.color[i]);
  }
  Result<PointMetrics> m = pointMetrics(ref, test);
  ASSERT_TRUE(m.ok());
  EXPECT_EQ(m->y_psnr_test_to_ref, kPsnrCap);
  EXPECT_EQ(m->yuv_psnr_test_to_ref, kPsnrCap);
  EXPECT_LT(m->y_psnr_ref_to_test, 20.0);
  EXPECT_NEAR(m->y_psnr_ref_to_test, 10.0 * std::log10(1.0 / m->ref_to_test.y_mse), 1e-9);
  EXPECT_EQ(m->y_psnr, m->y_psnr_ref_to_test);
  EXPECT_EQ(m->yuv_psnr, m->yuv_psnr_ref_to_test);
}

TEST(PointMetrics, ShiftedColoursGiveTheHandComputedYuvMse) {
  SurfelSet ref = planeGrid(10, 0.1);
  ref.color.assign(ref.size(), Eigen::Vector3f(0.25f, 0.5f, 0.75f));
  SurfelSet test = ref;
  test.color.assign(test.size(), Eigen::Vector3f(0.375f, 0.5f, 0.5f));  // ΔRGB = (1/8, 0, −1/4), exact in float
  Result<PointMetrics> m = pointMetrics(ref, test);
  ASSERT_TRUE(m.ok());
  const double dy = 0.2126 * 0.125 - 0.0722 * 0.25;  // 0.008525
  const double du = -0.1146 * 0.125 - 0.5 * 0.25;    // −0.139325
  const double dv = 0.5 * 0.125 + 0.0458 * 0.25;     // 0.07395
  for (const DirectedPointMetrics* d : {&m->ref_to_test, &m->test_to_ref}) {
    EXPECT_NEAR(d->y_mse, dy * dy, 1e-16);
    EXPECT_NEAR(d->u_mse, du * du, 1e-16);
    EXPECT_NEAR(d->v_mse, dv * dv, 1e-16);
  }
  EXPECT_NEAR(m->y_psnr, 10.0 * std::log10(1.0 / (dy * dy)), 1e-9);  // 41.386 dB
  EXPECT_NEAR(m->y_psnr, 41.386112, 1e-6);
  const double yuv = (6.0 * m->y_psnr + 10.0 * std::log10(1.0 / (du * du)) + 10.0 * std::log10(1.0 / (dv * dv))) / 8.0;
  EXPECT_NEAR(m->yuv_psnr, yuv, 1e-9);
  EXPECT_EQ(m->d1_psnr, kPsnrCap);  // the geometry is identical

  test.color.clear();
  Result<PointMetrics> grey = pointMetrics(ref, test);
  ASSERT_TRUE(grey.ok());
  EXPECT_FALSE(grey->has_color);
  EXPECT_TRUE(std::isnan(grey->y_psnr));
}

TEST(PointMetrics, EstimatesMissingNormalsAndSaysSo) {
  const double t = 0.01;
  const SurfelSet ref = planeGrid(20, 0.1);
  SurfelSet test = moved(ref, {0.0, 0.0, t});
  test.normal.clear();
  Result<PointMetrics> m = pointMetrics(ref, test, {.d2_normals = D2Normals::kOwn});
  ASSERT_TRUE(m.ok()) << m.status().toString();
  EXPECT_EQ(m->reference_normals, NormalSource::kGiven);
  EXPECT_EQ(m->test_normals, NormalSource::kEstimated);
  EXPECT_NEAR(m->ref_to_test.d2_mse, t * t, 1e-12);  // PCA normals of a plane are ±z
  EXPECT_NEAR(m->test_to_ref.d2_mse, t * t, 1e-17);

  SurfelSet two;  // too few points to estimate normals: D2 falls back to D1
  two.position = {{0, 0, 0}, {1, 0, 0}};
  Result<PointMetrics> small = pointMetrics(two, moved(two, {0.0, 0.3, 0.4}), {.d2_normals = D2Normals::kOwn});
  ASSERT_TRUE(small.ok());
  EXPECT_EQ(small->test_normals, NormalSource::kNone);
  EXPECT_NEAR(small->ref_to_test.d2_mse, 0.25, 1e-15);
  EXPECT_NEAR(small->ref_to_test.d1_mse, 0.25, 1e-15);
}

// reference: (0,0,0) normal +z, (1,0,0) normal +x, (5,0,0) normal +y; test: (0.45,0,0.2),
// (3.2,0,0), (6,0,0.1), with own normals +y that the default must not use.
// The first two reference points are nearest to test 0, which gets the mean (0.5, 0, 0.5), not
// renormalised; the third is nearest to test 2, which gets +y.
// ref → test: (−0.45,0,−0.2)·(0.5,0,0.5) = −0.325, (0.55,0,−0.2)·(0.5,0,0.5) = 0.175, (−1,0,−0.1)·y = 0.
// test → ref (the reference's normals): 0.2 onto +z at the origin, then 0 and 0 along +y.
TEST(PointMetrics, D2ProjectsOntoTheReferenceNormalsTransferredAsPcErrorDoes) {
  SurfelSet ref, test;
  ref.position = {{0, 0, 0}, {1, 0, 0}, {5, 0, 0}};
  ref.normal = {Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY()};
  test.position = {{0.45, 0, 0.2}, {3.2, 0, 0}, {6, 0, 0.1}};
  test.normal.assign(3, Eigen::Vector3d::UnitY());
  Result<PointMetrics> m = pointMetrics(ref, test);
  ASSERT_TRUE(m.ok()) << m.status().toString();
  EXPECT_EQ(m->test_normals, NormalSource::kTransferred);
  EXPECT_EQ(m->reference_normals, NormalSource::kGiven);
  EXPECT_NEAR(m->ref_to_test.d2_mse, (0.325 * 0.325 + 0.175 * 0.175) / 3.0, 1e-15);
  EXPECT_NEAR(m->test_to_ref.d2_mse, 0.04 / 3.0, 1e-15);

  // With the test's own normals (+y) every ref → test difference is orthogonal to them.
  Result<PointMetrics> own = pointMetrics(ref, test, {.d2_normals = D2Normals::kOwn});
  ASSERT_TRUE(own.ok());
  EXPECT_EQ(own->test_normals, NormalSource::kGiven);
  EXPECT_EQ(own->ref_to_test.d2_mse, 0.0);
  EXPECT_EQ(own->test_to_ref.d2_mse, m->test_to_ref.d2_mse);
  EXPECT_EQ(own->d1_psnr, m->d1_psnr);
}

TEST(PointMetrics, SameResultForAnyThreadCount) {
  SurfelSet ref, test;
  for (int i = 0; i < 30000; ++i) {
    const double z = 2.0 * uniformAt(11, 2 * i) - 1.0, phi = 2.0 * M_PI * uniformAt(11, 2 * i + 1);
    const double s = std::sqrt(1.0 - z * z);
    const Eigen::Vector3d u(s * std::cos(phi), s * std::sin(phi), z);
    ref.position.push_back(u);
    ref.normal.push_back(u);
    ref.color.emplace_back(static_cast<float>(uniformAt(12, i)), 0.5f, 0.5f);
    test.position.push_back(u * (1.0 + 0.01 * uniformAt(13, i)) + Eigen::Vector3d(0.001, 0.0, 0.0));
    test.normal.push_back(u);
    test.color.emplace_back(static_cast<float>(uniformAt(14, i)), 0.5f, 0.5f);
  }
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  Result<PointMetrics> one = pointMetrics(ref, test);
  omp_set_num_threads(3);
  Result<PointMetrics> three = pointMetrics(ref, test);
  omp_set_num_threads(threads);
  ASSERT_TRUE(one.ok() && three.ok());
  EXPECT_EQ(one->ref_to_test.d1_mse, three->ref_to_test.d1_mse);
  EXPECT_EQ(one->test_to_ref.d2_mse, three->test_to_ref.d2_mse);
  EXPECT_EQ(one->test_to_ref.y_mse, three->test_to_ref.y_mse);
  EXPECT_EQ(one->d1_psnr, three->d1_psnr);
  EXPECT_EQ(one->yuv_psnr, three->yuv_psnr);
  EXPECT_GT(one->ref_to_test.d1_mse, 0.0);
}

void expectSameMetrics(const PointMetrics& a, const PointMetrics& b) {
  for (auto [x, y] : {std::pair{&a.ref_to_test, &b.ref_to_test}, std::pair{&a.test_to_ref, &b.test_to_ref}}) {
    EXPECT_EQ(x->d1_mse, y->d1_mse);
    EXPECT_EQ(x->d2_mse, y->d2_mse);
    EXPECT_EQ(x->hausdorff2, y->hausdorff2);
  }
  EXPECT_EQ(a.peak, b.peak);
  EXPECT_EQ(a.d2_psnr, b.d2_psnr);
  EXPECT_EQ(a.reference_normals, b.reference_normals);
  EXPECT_EQ(a.test_normals, b.test_normals);
}

TEST(PointMetrics, APreparedReferenceMeasuresEachTestSetAsAFreshOneDoes) {
  // Reused for several test sets, in any order, with either D2 normals: no state carries over
  // from one measurement to the next, also where the reference's normals are estimated.
  SurfelSet with_normals = planeGrid(30, 0.1);
  for (std::size_t i = 0; i < with_normals.size(); ++i) with_normals.position[i].z() = 0.02 * uniformAt(21, i);
  SurfelSet without_normals = with_normals;
  without_normals.normal.clear();
  SurfelSet near = moved(planeGrid(25, 0.12), {0.01, 0.02, 0.03});
  SurfelSet far = moved(planeGrid(12, 0.25), {0.0, 0.0, -0.2});
  for (const SurfelSet* reference : {&with_normals, &without_normals}) {
    Result<PointMetricsReference> prepared = PointMetricsReference::prepare(*reference);
    ASSERT_TRUE(prepared.ok()) << prepared.status().toString();
    for (D2Normals normals : {D2Normals::kTransferred, D2Normals::kOwn})
      for (const SurfelSet* test : {&near, &far, &near}) {
        Result<PointMetrics> reused = prepared->against(*test, normals);
        Result<PointMetrics> fresh = pointMetrics(*reference, *test, {.d2_normals = normals});
        ASSERT_TRUE(reused.ok() && fresh.ok());
        expectSameMetrics(*reused, *fresh);
        EXPECT_GT(reused->ref_to_test.d2_mse, 0.0);
      }
  }
  // The offset copy's D2 both ways is its offset along the normal, squared (as above).
  Result<PointMetricsReference> plane = PointMetricsReference::prepare(planeGrid(20, 0.1));
  ASSERT_TRUE(plane.ok());
  Result<PointMetrics> lifted = plane->against(moved(planeGrid(20, 0.1), {0.0, 0.0, 0.05}));
  ASSERT_TRUE(lifted.ok());
  EXPECT_NEAR(lifted->ref_to_test.d2_mse, 0.0025, 1e-15);
  EXPECT_NEAR(lifted->test_to_ref.d2_mse, 0.0025, 1e-15);
  EXPECT_EQ(PointMetricsReference::prepare(SurfelSet{}).status().code(), ErrorCode::kInvalidArgument);
  EXPECT_EQ(PointMetricsReference::prepare(near, -1.0).status().code(), ErrorCode::kInvalidArgument);
  EXPECT_EQ(plane->against(SurfelSet{}).status().code(), ErrorCode::kInvalidArgument);
}

TEST(PointMetrics, RejectsEmptySetsAndBadPeaks) {
  const SurfelSet plane = planeGrid(4, 0.1);
  EXPECT_EQ(pointMetrics(SurfelSet{}, plane).status().code(), ErrorCode::kInvalidArgument);
  EXPECT_EQ(pointMetrics(plane, SurfelSet{}).status().code(), ErrorCode::kInvalidArgument);
  EXPECT_EQ(pointMetrics(plane, plane, {.peak = -1.0}).status().code(), ErrorCode::kInvalidArgument);
  SurfelSet point;
  point.position = {{1, 2, 3}};
  EXPECT_EQ(pointMetrics(point, plane).status().code(), ErrorCode::kInvalidArgument);  // no box: give a peak
  EXPECT_TRUE(pointMetrics(point, plane, {.peak = 1.0}).ok());
}

}  // namespace
}  // namespace surfelwave
