// The MPEG point-cloud metrics with pc_error semantics (ALGORITHMS.md §7, after the MERL/MPEG
// `pcc_distortion.cpp`): D1 point-to-point and D2 point-to-plane MSE, Hausdorff, and BT.709 YCbCr
// colour MSE, each directed both ways and made symmetric by the larger MSE; geometry PSNR with the
// factor 3 of pc_error's getPSNR(mse, peak, 3).
// D2 of reference → test projects onto the reference's normals transferred to the test points, as
// pc_error's scaleNormals does (D2Normals::kOwn uses the test set's own instead).
// Departures: ties at equal distance are not averaged (pc_error's optional averaging), neither for
// colour nor for the normal transfer; the default peak is the reference's bounding-box diagonal
// (as mmetric), not pc_error's largest nearest-neighbour distance.
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "surfelwave/metrics.h"
#include "surfelwave/prep.h"
#include "util/knn.h"
#include "util/morton.h"

namespace surfelwave {
namespace {

// Points per reduction block: per-point terms are summed in index order inside a block and the
// block sums in block order, which fixes the rounding whatever the thread count.
constexpr std::size_t kBlock = 4096;

struct BlockSums {
  double d1 = 0.0, d2 = 0.0, hausdorff2 = 0.0, y = 0.0, u = 0.0, v = 0.0;
};

double geometryPsnr(double mse, double peak) {
  if (!(mse > 0.0)) return kPsnrCap;
  return std::min(kPsnrCap, 10.0 * std::log10(3.0 * peak * peak / mse));
}

double colourPsnr(double mse) {
  if (std::isnan(mse)) return mse;
  if (!(mse > 0.0)) return kPsnrCap;
  return std::min(kPsnrCap, 10.0 * std::log10(1.0 / mse));
}

// Each point's nearest point of the tree's set. The queries run in Morton order, so that
// consecutive searches walk the same leaves (a decoded grid lists its vertices coarse level first),
// and each search starts within the distance from its point to the previous query's answer
// (`tree_points`, the points the tree was built over; a bound from the previous nearest distance
// plus the step between the queries prunes less and measured slower).
std::vector<uint32_t> nearestOf(const std::vector<Eigen::Vector3d>& points,
                                const std::vector<Eigen::Vector3d>& tree_points, const PointKdTree& tree) {
  std::vector<uint32_t> nearest(points.size());
  const std::vector<uint32_t> order = mortonOrder(points);
#pragma omp parallel
  {
    bool seeded = false;
    uint32_t previous = 0;
#pragma omp for schedule(static)
    for (std::size_t k = 0; k < points.size(); ++k) {
      const uint32_t i = order[k];
      double dist2 = 0.0;
      if (seeded) {
        nearest[i] = tree.nearestWithin(points[i], (points[i] - tree_points[previous]).squaredNorm(), &dist2);
      } else {
        tree.knn(points[i], 1, &nearest[i], &dist2);
        seeded = true;
      }
      previous = nearest[i];
    }
  }
  return nearest;
}

// A → B over the points of `a`, `nearest` the nearest point of b to each; `b_normal` empty means
// "no normals" (D2 = D1), colours are used when both are non-empty.
DirectedPointMetrics directedMetrics(const std::vector<Eigen::Vector3d>& a, const std::vector<Eigen::Vector3f>& a_color,
                                     const std::vector<uint32_t>& nearest, const std::vector<Eigen::Vector3d>& b,
                                     const std::vector<Eigen::Vector3d>& b_normal,
                                     const std::vector<Eigen::Vector3f>& b_color) {
  const std::size_t n = a.size();
  const bool colour = !a_color.empty() && !b_color.empty();
  const std::size_t blocks = (n + kBlock - 1) / kBlock;
  std::vector<BlockSums> sums(blocks);
  const auto block_count = static_cast<std::ptrdiff_t>(blocks);
#pragma omp parallel for schedule(dynamic, 1)
  for (std::ptrdiff_t blk = 0; blk < block_count; ++blk) {
    BlockSums s;
    const std::size_t begin = static_cast<std::size_t>(blk) * kBlock, end = std::min(n, begin + kBlock);
    for (std::size_t i = begin; i < end; ++i) {
      const uint32_t j = nearest[i];
      const Eigen::Vector3d d = a[i] - b[j];
      const double e1 = d.squaredNorm();
      double e2 = e1;
      if (!b_normal.empty()) {
        const double along = d.dot(b_normal[j]);
        if (std::isfinite(along)) e2 = along * along;
      }
      s.d1 += e1;
      s.d2 += e2;
      s.hausdorff2 = std::max(s.hausdorff2, e1);
      if (colour) {
        const Eigen::Vector3d c = (a_color[i].cast<double>() - b_color[j].cast<double>());
        const double dy = 0.2126 * c.x() + 0.7152 * c.y() + 0.0722 * c.z();
        const double du = -0.1146 * c.x() - 0.3854 * c.y() + 0.5 * c.z();
        const double dv = 0.5 * c.x() - 0.4542 * c.y() - 0.0458 * c.z();
        s.y += dy * dy;
        s.u += du * du;
        s.v += dv * dv;
      }
    }
    sums[static_cast<std::size_t>(blk)] = s;
  }
  BlockSums total;
  for (const BlockSums& s : sums) {
    total.d1 += s.d1;
    total.d2 += s.d2;
    total.hausdorff2 = std::max(total.hausdorff2, s.hausdorff2);
    total.y += s.y;
    total.u += s.u;
    total.v += s.v;
  }
  const double count = static_cast<double>(n);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  DirectedPointMetrics m;
  m.d1_mse = total.d1 / count;
  m.d2_mse = total.d2 / count;
  m.hausdorff2 = total.hausdorff2;
  m.y_mse = colour ? total.y / count : nan;
  m.u_mse = colour ? total.u / count : nan;
  m.v_mse = colour ? total.v / count : nan;
  return m;
}

// The set's normals, or estimated ones in `storage`.
Result<NormalSource> normalsFor(const SurfelSet& set, std::vector<Eigen::Vector3d>& storage,
                                const std::vector<Eigen::Vector3d>*& normals) {
  if (set.hasNormals()) {
    normals = &set.normal;
    return NormalSource::kGiven;
  }
  normals = &storage;
  if (set.size() < 3) return NormalSource::kNone;
  SurfelSet copy;
  copy.position = set.position;
  if (Status s = estimateNormals(copy); !s.ok()) return s;
  storage = std::move(copy.normal);
  return NormalSource::kEstimated;
}

// The reference's normals moved onto the test points (pc_error's scaleNormals without averaging
// over ties): the mean of the normals of the reference points whose nearest test point it is.
// Accumulated in reference order, so the sums are the same for any thread count. pc_error gives a
// test point that receives none its nearest reference point's normal; D2 of reference → test
// never reads those (it only visits nearest test points), so they are left zero here.
// `nearest_test`: each reference point's nearest test point.
std::vector<Eigen::Vector3d> transferredNormals(const std::vector<Eigen::Vector3d>& reference,
                                                const std::vector<Eigen::Vector3d>& reference_normal,
                                                const std::vector<uint32_t>& nearest_test, std::size_t test_size) {
  std::vector<Eigen::Vector3d> normal(test_size, Eigen::Vector3d::Zero());
  std::vector<uint32_t> count(test_size, 0);
  for (std::size_t i = 0; i < reference.size(); ++i) {
    normal[nearest_test[i]] += reference_normal[i];
    ++count[nearest_test[i]];
  }
  for (std::size_t j = 0; j < test_size; ++j)
    if (count[j] > 1) normal[j] /= double(count[j]);
  return normal;
}

}  // namespace

struct PointMetricsReference::Impl {
  SurfelSet reference;  // a copy: the tree points into it
  double peak = 0.0;
  std::vector<Eigen::Vector3d> normal_storage;
  const std::vector<Eigen::Vector3d>* normals = nullptr;
  NormalSource normal_source = NormalSource::kGiven;
  std::unique_ptr<PointKdTree> tree;
};

PointMetricsReference::PointMetricsReference() = default;
PointMetricsReference::PointMetricsReference(PointMetricsReference&&) noexcept = default;
PointMetricsReference& PointMetricsReference::operator=(PointMetricsReference&&) noexcept = default;
PointMetricsReference::~PointMetricsReference() = default;

Result<PointMetricsReference> PointMetricsReference::prepare(const SurfelSet& reference, double peak) {
  if (reference.empty()) return Status(ErrorCode::kInvalidArgument, "pointMetrics: the reference set is empty");
  if (!reference.consistent())
    return Status(ErrorCode::kInvalidArgument, "pointMetrics: a set has attributes of the wrong length");
  if (!(peak >= 0.0) || !std::isfinite(peak))
    return Status(ErrorCode::kInvalidArgument, "pointMetrics: peak must be a finite number >= 0");
  PointMetricsReference out;
  out.impl_ = std::make_unique<Impl>();
  Impl& r = *out.impl_;
  r.reference.position = reference.position;
  r.reference.normal = reference.normal;
  r.reference.color = reference.color;
  r.peak = peak > 0.0 ? peak : boundingBox(reference.position).diagonal();
  if (!(r.peak > 0.0))
    return Status(ErrorCode::kInvalidArgument,
                  "pointMetrics: the reference's bounding box is a single point; give the peak explicitly");
  Result<NormalSource> source = normalsFor(r.reference, r.normal_storage, r.normals);
  if (!source.ok()) return source.status();
  r.normal_source = *source;
  r.tree = std::make_unique<PointKdTree>(r.reference.position);
  return out;
}

Result<PointMetrics> PointMetricsReference::against(const SurfelSet& test, D2Normals normals) const {
  if (test.empty()) return Status(ErrorCode::kInvalidArgument, "pointMetrics: the test set is empty");
  if (!test.consistent()) return Status(ErrorCode::kInvalidArgument, "pointMetrics: a set has attributes of the wrong length");
  const Impl& r = *impl_;
  const SurfelSet& reference = r.reference;
  PointMetrics m;
  m.peak = r.peak;
  m.reference_normals = r.normal_source;
  std::vector<Eigen::Vector3d> test_storage;
  const std::vector<Eigen::Vector3d>* test_normals = nullptr;
  // Each reference point's nearest test point serves the normal transfer and D2 of reference → test.
  // (The tree is built over the test points in their own order: among points at equal distance, as a
  // quantised cloud's duplicates are, the search's order picks one, and pc_error's is the file's.)
  const std::vector<uint32_t> nearest_test = nearestOf(reference.position, test.position, PointKdTree(test.position));
  if (normals == D2Normals::kOwn || r.normal_source == NormalSource::kNone) {
    Result<NormalSource> test_source = normalsFor(test, test_storage, test_normals);
    if (!test_source.ok()) return test_source.status();
    m.test_normals = *test_source;
  } else {
    test_storage = transferredNormals(reference.position, *r.normals, nearest_test, test.size());
    test_normals = &test_storage;
    m.test_normals = NormalSource::kTransferred;
  }
  m.ref_to_test =
      directedMetrics(reference.position, reference.color, nearest_test, test.position, *test_normals, test.color);
  m.test_to_ref = directedMetrics(test.position, test.color, nearestOf(test.position, reference.position, *r.tree), reference.position,
                                  *r.normals, reference.color);

  const DirectedPointMetrics &a = m.ref_to_test, &b = m.test_to_ref;
  m.d1_psnr = geometryPsnr(std::max(a.d1_mse, b.d1_mse), m.peak);
  m.d2_psnr = geometryPsnr(std::max(a.d2_mse, b.d2_mse), m.peak);
  m.d1_psnr_ref_to_test = geometryPsnr(a.d1_mse, m.peak);
  m.d1_psnr_test_to_ref = geometryPsnr(b.d1_mse, m.peak);
  m.d2_psnr_ref_to_test = geometryPsnr(a.d2_mse, m.peak);
  m.d2_psnr_test_to_ref = geometryPsnr(b.d2_mse, m.peak);
  m.hausdorff = std::sqrt(std::max(a.hausdorff2, b.hausdorff2));
  m.has_color = reference.hasColors() && test.hasColors();
  auto yuv = [](double y, double u, double v) { return (6.0 * colourPsnr(y) + colourPsnr(u) + colourPsnr(v)) / 8.0; };
  if (m.has_color) {
    m.y_psnr = colourPsnr(std::max(a.y_mse, b.y_mse));
    m.yuv_psnr = yuv(std::max(a.y_mse, b.y_mse), std::max(a.u_mse, b.u_mse), std::max(a.v_mse, b.v_mse));
    m.y_psnr_ref_to_test = colourPsnr(a.y_mse);
    m.y_psnr_test_to_ref = colourPsnr(b.y_mse);
    m.yuv_psnr_ref_to_test = yuv(a.y_mse, a.u_mse, a.v_mse);
    m.yuv_psnr_test_to_ref = yuv(b.y_mse, b.u_mse, b.v_mse);
  } else {
    m.y_psnr = m.yuv_psnr = m.y_psnr_ref_to_test = m.y_psnr_test_to_ref = m.yuv_psnr_ref_to_test =
        m.yuv_psnr_test_to_ref = std::numeric_limits<double>::quiet_NaN();
  }
  return m;
}

Result<PointMetrics> pointMetrics(const SurfelSet& reference, const SurfelSet& test,
                                  const PointMetricsOptions& options) {
  if (reference.empty() || test.empty())
    return Status(ErrorCode::kInvalidArgument,
                  std::string("pointMetrics: the ") + (reference.empty() ? "reference" : "test") + " set is empty");
  Result<PointMetricsReference> prepared = PointMetricsReference::prepare(reference, options.peak);
  if (!prepared.ok()) return prepared.status();
  return prepared->against(test, options.d2_normals);
}

}  // namespace surfelwave
