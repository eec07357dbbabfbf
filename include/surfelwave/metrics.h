// Quality metrics between a reference surfel set and a test (decoded) one: the MLS surface error
// the paper reports (Darom et al. 2006 §4.2, after Ochotta & Saupe 2004; ALGORITHMS.md §6) and
// the MPEG pc_error point metrics D1, D2, Hausdorff and colour PSNR (ALGORITHMS.md §7).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <memory>
#include <vector>

#include "surfelwave/status.h"
#include "surfelwave/surfel_set.h"

namespace surfelwave {

// The PSNR reported for a zero MSE (identical sets), in dB; no PSNR is ever reported above it.
constexpr double kPsnrCap = 999.99;

// ---- pc_error point metrics (src/metrics/point_metrics.cpp) ----

// The normals D2 of reference → test projects onto (test → reference always uses the reference's).
enum class D2Normals {
  // pc_error's: the reference's normals moved onto the test points. Each reference point adds its
  // normal to its nearest test point, which takes the mean of what it received (not renormalised).
  kTransferred,
  kOwn,  // the test set's own normals (estimated when it has none)
};

struct PointMetricsOptions {
  double peak = 0.0;  // p of the geometry PSNR, input units; 0: the bounding-box diagonal of the reference
  D2Normals d2_normals = D2Normals::kTransferred;
};

// Where the normals used by D2 came from, per set.
enum class NormalSource {
  kGiven,        // the set's own normals
  kEstimated,    // estimateNormals (PCA of 16 neighbours) on a copy: the set had none
  kNone,         // too few points to estimate (< 3): D2 falls back to D1, as pc_error does for NaN normals
  kTransferred,  // the test set's: the reference's, transferred (D2Normals::kTransferred)
};

// One direction A → B: every point a of A against its nearest neighbour b in B (ties: the one
// the k-d tree returns, deterministic).
struct DirectedPointMetrics {
  double d1_mse = 0.0;      // mean |a − b|², input units²
  double d2_mse = 0.0;      // mean ((a − b) · n_b)², n_b the normal at b (D2Normals), input units²
  double hausdorff2 = 0.0;  // max |a − b|², input units²
  double y_mse = 0.0;       // mean squared difference of BT.709 Y (colours 0..1) of a and of b; NaN without colour
  double u_mse = 0.0;       // same for Cb
  double v_mse = 0.0;       // same for Cr
};

struct PointMetrics {
  double peak = 0.0;  // the p used, input units
  DirectedPointMetrics ref_to_test, test_to_ref;
  double d1_psnr = 0.0;    // 10·log10(3p² / max(D1 MSE both ways)), dB, at most kPsnrCap
  double d2_psnr = 0.0;    // same with the D2 MSEs
  double d1_psnr_ref_to_test = 0.0, d1_psnr_test_to_ref = 0.0;  // from one direction's MSE (pc_error's
  double d2_psnr_ref_to_test = 0.0, d2_psnr_test_to_ref = 0.0;  // mse1 and mse2; the symmetric is the smaller)
  double hausdorff = 0.0;  // sqrt(max of hausdorff2 both ways), input units
  double y_psnr = 0.0;     // 10·log10(1 / max(Y MSE both ways)), dB, at most kPsnrCap; NaN unless both have colour
  double yuv_psnr = 0.0;   // (6·PSNR_Y + PSNR_U + PSNR_V) / 8, each from its symmetric (max) MSE; NaN likewise
  double y_psnr_ref_to_test = 0.0, y_psnr_test_to_ref = 0.0;      // the same from one direction's MSE
  double yuv_psnr_ref_to_test = 0.0, yuv_psnr_test_to_ref = 0.0;  // (the symmetric value is the smaller)
  bool has_color = false;  // both sets have colour
  NormalSource reference_normals = NormalSource::kGiven;  // used for test → reference D2
  NormalSource test_normals = NormalSource::kGiven;       // used for reference → test D2
};

// pc_error semantics: nearest neighbours by k-d tree in both directions; D2 with the normal at the
// nearest point in the other set (the reference's normals, estimated when it has none, and moved
// onto the test points as options.d2_normals says); colour of the nearest neighbour (no averaging
// over ties). Symmetric values take the larger MSE, i.e. the smaller PSNR. Fails with
// kInvalidArgument for an empty set or a non-positive peak (a reference whose bounding box is a
// point needs options.peak). Cost: two k-d tree builds and a few 1-NN queries per point,
// O((N + M) log(N + M)), parallel over points; the per-point terms are summed in
// fixed blocks in a fixed order, so the result is identical for any thread count.
Result<PointMetrics> pointMetrics(const SurfelSet& reference, const SurfelSet& test,
                                  const PointMetricsOptions& options = {});

// The reference's half of pointMetrics, prepared once for measuring many test sets against it
// (the codec's searches): its k-d tree, its normals (estimated once when it has none) and the
// peak. against(test, normals) equals pointMetrics(reference, test, {peak, normals}) bit for bit;
// prepare fails as pointMetrics does on a bad reference or peak. It keeps a copy of the
// reference's positions, normals and colours: the set need not outlive it.
class PointMetricsReference {
 public:
  static Result<PointMetricsReference> prepare(const SurfelSet& reference, double peak = 0.0);
  Result<PointMetrics> against(const SurfelSet& test, D2Normals normals = D2Normals::kTransferred) const;

  PointMetricsReference(PointMetricsReference&&) noexcept;
  PointMetricsReference& operator=(PointMetricsReference&&) noexcept;
  ~PointMetricsReference();

 private:
  PointMetricsReference();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// ---- MLS surface error (src/metrics/mls_error.cpp) ----

struct MlsErrorOptions {
  // h = bandwidth_factor × (mean distance from the sample of the defining set nearest the query to
  // its 8 nearest other samples). ALGORITHMS.md §6.2 fixes it at 2.
  double bandwidth_factor = 2.0;
};

struct MlsError {
  double ref_to_test = 0.0;  // d(S, Ŝ) of eq. 5: RMS over reference points of the distance below, input units
  double test_to_ref = 0.0;  // d(Ŝ, S), RMS over test points, input units
  double e_rms = 0.0;        // max of the two / d_bb (eq. 6)
  double d_bb = 0.0;         // diagonal of the intersection of the two bounding boxes (an axis on which
                             // they are disjoint counts 0, so parallel planes work), input units
  double psnr = 0.0;         // 20·log10(1 / e_rms), dB, at most kPsnrCap
  // Per point of each set, eq. 4: |q − Π_other(q)| with q = Π_own(a), input units. N and M entries.
  std::vector<double> per_point_ref, per_point_test;
  bool d_bb_from_reference = false;  // that diagonal is 0: d_bb is the reference's own diagonal instead
  std::size_t not_converged = 0;     // projections still moving after 20 iterations (last iterate used)
  std::size_t isolated = 0;          // projections with no sample within 3h (the nearest sample used instead)
};

// The paper's geometry error. Both MLS surfaces use the Alexa–Adamson 2004 "almost orthogonal"
// projection with Gaussian weights exp(−d²/h²) over the samples within 3h whose normals face the
// same side as the nearest sample's, iterated until it moves less than 1e-6·h (at most 20 times).
// As in the paper (eq. 4) each point is first projected onto its own set's surface and that foot
// point onto the other's, so that a set measured against itself gives 0 (to ~1e-6·h) even where the
// MLS surface does not pass through the samples (on a sphere of radius R it lies ~h²/2R inside).
// Needs normals on both sets (kMissingProperty otherwise; orientations must agree within each set,
// not between the sets) and at least 2 points in each (kInvalidArgument). Cost: per set one sort,
// one k-d tree and one 9-NN query per point; per point one 1-NN query and two projections, each
// about three passes over the ~190 samples within 3h. Parallel over points; identical for any
// thread count (and with or without AVX2).
Result<MlsError> mlsError(const SurfelSet& reference, const SurfelSet& test, const MlsErrorOptions& options = {});

// The reference's half of mlsError, prepared once for measuring many test sets against it (the
// codec's level and rate searches): its MLS surface and each of its points projected onto it.
// against(test) equals mlsError(reference, test, options) bit for bit; prepare fails as mlsError
// does on a bad reference or options. The reference set need not outlive it.
class MlsReference {
 public:
  static Result<MlsReference> prepare(const SurfelSet& reference, const MlsErrorOptions& options = {});
  Result<MlsError> against(const SurfelSet& test) const;

  MlsReference(MlsReference&&) noexcept;
  MlsReference& operator=(MlsReference&&) noexcept;
  ~MlsReference();

 private:
  MlsReference();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Π_S(x) for each of `points` (input units, any number): the projection above onto the MLS surface
// of `surface` (needs normals, at least 2 points), with h taken at the sample nearest each point.
// Cost: as one direction of mlsError without the self-projection.
Result<std::vector<Eigen::Vector3d>> mlsProject(const SurfelSet& surface, const std::vector<Eigen::Vector3d>& points,
                                                const MlsErrorOptions& options = {});

}  // namespace surfelwave
