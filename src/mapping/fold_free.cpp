// A fold-free spherical map of a genus-0 surfel set (beyond Darom et al. 2006, whose §3 maps by
// dense spherical MDS; ALGORITHMS.md §4.3b: MDS folds whole sides of a shape over).
//
// 1. A start that cannot fold globally (when `sphere` is empty): a Tutte / harmonic embedding
//    (Tutte 1963; of point sets, Zwicker & Gotsman 2004; spherical, Gotsman, Gu & Sheffer 2003),
//    solved as one sparse SPD system instead of thousands of "move to the normalised mean of the
//    neighbours" sweeps. The K surfels nearest (geodesically) to a central surfel b form a cap,
//    pinned by its polar chart (tangent-plane angle about n_b, radius r_cap / g, so b goes to
//    infinity); every other surfel is harmonic in the plane (graph Laplacian, weights 1/length²);
//    the plane goes to the sphere by inverse stereographic projection. A harmonic map onto a
//    convex domain is one-to-one (Radó–Kneser–Choquet; Tutte for planar graphs). The surfel graph
//    is not planar, so a few local folds may remain; they are repaired as in 3 (on the shared
//    models the start has at most 0.06 % folded surfels). The map is then centred by Möbius
//    transformations (area centroid to the origin), which keep every orientation.
// 2. Distance distortion, reduced with a barrier that keeps every local map oriented:
//      E = Σ_t Σ_j w_tj (d_tj − δ_tj)² / Σ w δ²  +  μ · mean_i a_i log² q_i,
//    μ = FoldFreeOptions::barrier_weight, δ = g / scale, w_tj = 1 / max(δ_tj, δ_min)² (relative
//    errors, which eq. 3 measures, rather than S_D, which long distances dominate and whose
//    relaxation §4.3b found to raise eq. 3),
//    a_i the surfel's area weight, q_i = 2 det M_i / |M_i|²_F ∈ (−1, 1] with M_i the
//    least-squares 2×2 map of foldedFraction (surfel tangent plane → sphere tangent plane) in the
//    surface metric. q is scale-free, so the barrier does not resist the inflation of the limbs
//    the harmonic map crushes (by up to e⁷ on the armadillo); it is infinite at q = 0, and is
//    active everywhere, which couples neighbours so that Newton steps move crushed regions
//    coherently (a barrier active only near q = 0 left them crushed: eq. 3 0.53 against 0.25).
//    Minimiser: inexact Gauss–Newton (block-Jacobi preconditioned CG on the GN Hessian: per point
//    stress blocks plus Σ curv ∇q ∇qᵀ), per-point step halving while any q would fall below a
//    quarter of its value (fraction to the boundary), Armijo backtracking, normalising
//    retraction. No iterate folds. With FoldFreeOptions::refit_scale the scale is refitted to the
//    relaxed map (the closed-form minimiser of the reference rows' relative error) and the map
//    relaxed again, and a given map that the repair leaves fold-free is relaxed as a whole.
// 3. Repair (of a given `sphere`, or of the start): the folded surfels (q ≤ 0) are grown by a few
//    graph rings; each connected region is refilled harmonically in the gnomonic chart of its
//    boundary (Dirichlet data from the unfolded rest); references inside it are re-placed by
//    least squares against the fixed rest and then held (freeing them with the region couples
//    every region point to every reference, which the per-point blocks resolve slowly); folds
//    left are untangled by a finite penalty on q < 0.1; then the region alone is relaxed by the
//    objective of 2. Regions that do not come out clean are grown (2, 4, 8, 16 rings). A given map
//    is only repaired, not relaxed as a whole, so what was not folded does not move.
//    When the folds are global (more than a third of the surfels after growth: a mirrored side,
//    as MDS makes of the bunny) no local repair can undo them, and the map is rebuilt by 1 and 2;
//    the report's steps are then named "rebuilt-…".
// 4. Large sets (from kMultilevelMin surfels): 1 and 2 on a Poisson-disk subset of about
//    kCoarseTarget surfels (from kMaxCoarsening · kMultilevelMin, 1 / kMaxCoarsening of the set,
//    itself mapped through a subset; every reference kept), whose graph joins two kept surfels when their
//    cells in the full graph touch (one multi-source Dijkstra; this keeps the full graph's
//    topology). Every other surfel is then placed by the first-order (least-squares local) maps
//    of the nearby kept surfels, the resulting scattered folds are untangled by the penalty alone
//    (over kUntangleRings rings around the folds left, renewed every kUntangleRound steps),
//    repaired as in 3, and kFineIterations Newton steps of 2 follow on all surfels. If that does
//    not end fold-free, 1 and 2 run on the full set (up to kDirectHarmonicMax surfels; above, the
//    multilevel map is kept with its folds, which the report counts).
//
// Cost: step 2 is O(n·N) per evaluation (n references) plus O(E) per CG product; a few hundred
// Newton steps on crushed shapes (the armadillo, 14.6k surfels: 24 s, mapping_bench --quick).
// Determinism: every reduction is summed in fixed blocks in order, so results do not depend on
// the thread count; the sparse factorisations are sequential.
#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <memory>
#include <numbers>
#include <numeric>
#include <queue>
#include <string>

#include <omp.h>

#include "surfelwave/mapping.h"
#include "surfelwave/prep.h"
#include "util/knn.h"
#include "util/random.h"

namespace surfelwave {
namespace {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;

constexpr std::size_t kBlock = 512;
// Points per block of the stress loop: its per-point arrays stay within the L1 cache.
constexpr std::size_t kStressBlock = 256;
// Loops over fewer items run on one thread: on a shared machine a thread that waits for a
// descheduled sibling at every barrier costs more than the work. The light loops (a few
// neighbours per item: the CG products and dot products, the penalty terms) wait for more: on
// the bunny's 4,507-surfel subset their barriers cost more than they saved even on an idle
// machine, and under load its relaxation took 4 to 5 times as long as alone.
constexpr std::size_t kParallelMin = 2048;
constexpr std::size_t kParallelMinLight = 16384;
constexpr double kInf = std::numeric_limits<double>::infinity();

// Tuning (chosen on the shared models; see the opening comment).
constexpr double kDeltaMin = 0.05;    // relative-stress weights 1 / max(δ, δ_min)², arc in radians
constexpr double kUntangleQ0 = 0.1;   // untangling penalty ν (q0 − q)² below q0
constexpr double kUntangleNu = 20.0;
constexpr double kKeepFraction = 0.25;  // a step may not lower any q below this fraction of its value
constexpr double kMaxStepRad = 0.2;    // largest point move per line-search trial
constexpr std::size_t kMultilevelMin = 20000;  // from this many surfels, solve on a subset first
constexpr std::size_t kCoarseTarget = 5000;    // its size
constexpr std::size_t kMaxCoarsening = 32;     // from kMaxCoarsening · kMultilevelMin: a subset of 1 / that
constexpr int kFineIterations = 10;            // Newton steps on all surfels after the subset
constexpr int kUntangleRound = 5;              // Newton steps of the untangling between shrinks of its free set
constexpr int kUntangleRings = 3;              // graph rings around each fold that the untangling frees
// Runs that must end fold-free, and the subset's relaxation, whose map every finer step starts
// from, stop when the energy falls by less than this over ten steps; other relaxations stop at
// FoldFreeOptions::relax_stop.
constexpr double kStrictStop = 1e-5;
// The refits of the distance scale to a relaxed map (step 2): at most this many, while the
// scale moves by more than this fraction.
constexpr int kScaleRefits = 2;
constexpr double kScaleRefitTolerance = 0.01;
// Above this many surfels the full-set fallback of 4 is not tried: its sparse LDLT of the graph
// Laplacian fills in beyond reach (1.28M surfels: over 7.5 GB and still factorising after 5 min).
constexpr std::size_t kDirectHarmonicMax = 400000;

// Cephes' atan rational approximation on [0, π/4]: atan(t) ≈ t + t z P(z) / Q(z), z = t², with
// Q monic (its leading 1 is not stored). Both arc functions below evaluate these by Horner.
constexpr double kAtanP[5] = {-8.750608600031904122785e-1, -1.615753718733365076637e1, -7.500855792314704667340e1,
                              -1.228866684490136173410e2, -6.485021904942025371773e1};
constexpr double kAtanQ[5] = {2.485846490142306297962e1, 1.650270098316988542046e2, 4.328810604912902668951e2,
                              4.853903996359136964868e2, 1.945506571482613964425e2};

// atan2(s, c) for s ≥ 0, in [0, π]: the approximation above (error below 1e-15), about twice as
// fast as the library call and branch-free.
inline double arcFromSinCos(double s, double c) {
  const double ac = std::abs(c);
  const double num = std::min(s, ac), den = std::max(s, ac);  // atan(num / den) ∈ [0, π/4]
  const bool mid = num > 0.66 * den;                           // then atan(t) = π/4 + atan((t − 1)/(t + 1))
  const double t = den > 0.0 ? (mid ? (num - den) / (num + den) : num / den) : 0.0;
  const double z = t * t;
  const double p = (((kAtanP[0] * z + kAtanP[1]) * z + kAtanP[2]) * z + kAtanP[3]) * z + kAtanP[4];
  const double q = ((((z + kAtanQ[0]) * z + kAtanQ[1]) * z + kAtanQ[2]) * z + kAtanQ[3]) * z + kAtanQ[4];
  double a = (mid ? std::numbers::pi / 4 : 0.0) + t + t * z * p / q;
  a = s > ac ? std::numbers::pi / 2 - a : a;
  return c < 0.0 ? std::numbers::pi - a : a;
}

void tangentBasis(const Vec3& n, Vec3& e1, Vec3& e2) {
  const Vec3 helper = std::abs(n.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
  e1 = n.cross(helper).normalized();
  e2 = n.cross(e1);
}

Vec3 tangentPart(const Vec3& v, const Vec3& x) { return v - v.dot(x) * x; }

// Deterministic parallel sums: fixed blocks, summed in block order.
class BlockSum {
 public:
  template <class F>
  double operator()(std::size_t n, F&& f) {
    const std::size_t blocks = (n + kBlock - 1) / kBlock;
    if (partial_.size() < blocks) partial_.resize(blocks);
#pragma omp parallel for schedule(static) if (n >= kParallelMinLight)
    for (std::size_t b = 0; b < blocks; ++b) {
      double s = 0.0;
      const std::size_t end = std::min(n, (b + 1) * kBlock);
      for (std::size_t i = b * kBlock; i < end; ++i) s += f(i);
      partial_[b] = s;
    }
    double s = 0.0;
    for (std::size_t b = 0; b < blocks; ++b) s += partial_[b];
    return s;
  }

 private:
  std::vector<double> partial_;
};

// The least-squares local maps of foldedFraction, per surfel i with graph neighbours j:
// M_i = Σ_j (x_j − x_i) ã_jᵀ with ã_j = G_i⁻¹ a_j, a_j the tangent-plane coordinates of p_j − p_i
// and G_i = Σ a aᵀ; det M_i has the sign of foldedFraction's determinant.
struct LocalMaps {
  const SurfelGraph* graph = nullptr;
  std::vector<Vec2> coef;      // per CSR entry (i → j): ã_j
  std::vector<Vec2> self;      // per surfel: −Σ_j ã_j
  std::vector<uint8_t> active; // the neighbours span the tangent plane
  std::vector<Vec2> coef_in;   // per CSR entry (j → i): the coef of the entry (i → j), ã_j of surfel i
  std::vector<double> area;    // per surfel, mean 1
};

// p_j − p_i in the tangent basis (e1, e2) of surfel i's normal: the offsets both the local maps and
// the smoothing's affine fits are built on.
inline Vec2 tangentOffset(const SurfelSet& surfels, std::size_t i, uint32_t j, const Vec3& e1, const Vec3& e2) {
  const Vec3 d = surfels.position[j] - surfels.position[i];
  return Vec2(d.dot(e1), d.dot(e2));
}

// `incoming`: also coef_in, which only the objective's gradient reads.
LocalMaps buildLocalMaps(const SurfelSet& surfels, const SurfelGraph& graph, bool incoming = true) {
  const std::size_t n = graph.vertexCount();
  LocalMaps maps;
  maps.graph = &graph;
  maps.coef.assign(graph.targets.size(), Vec2::Zero());
  maps.self.assign(n, Vec2::Zero());
  maps.active.assign(n, 0);
  if (incoming) maps.coef_in.assign(graph.targets.size(), Vec2::Zero());
  maps.area.assign(n, 1.0);
#pragma omp parallel for schedule(dynamic, 1024) if (n >= kParallelMin)
  for (std::size_t i = 0; i < n; ++i) {
    Vec3 e1, e2;
    tangentBasis(surfels.normal[i], e1, e2);
    Eigen::Matrix2d gram = Eigen::Matrix2d::Zero();
    for (uint32_t k = graph.offsets[i]; k < graph.offsets[i + 1]; ++k) {
      maps.coef[k] = tangentOffset(surfels, i, graph.targets[k], e1, e2);
      gram += maps.coef[k] * maps.coef[k].transpose();
    }
    const double det = gram.determinant(), trace = gram.trace();
    if (graph.offsets[i + 1] - graph.offsets[i] >= 2 && trace > 0.0 && det > 1e-8 * trace * trace) {
      maps.active[i] = 1;
      const Eigen::Matrix2d inverse = gram.inverse();
      Vec2 sum = Vec2::Zero();
      for (uint32_t k = graph.offsets[i]; k < graph.offsets[i + 1]; ++k) {
        maps.coef[k] = inverse * maps.coef[k];
        sum += maps.coef[k];
      }
      maps.self[i] = -sum;
    } else {
      for (uint32_t k = graph.offsets[i]; k < graph.offsets[i + 1]; ++k) maps.coef[k].setZero();
    }
  }
  if (incoming) {
#pragma omp parallel for schedule(dynamic, 1024) if (n >= kParallelMin)
    for (std::size_t j = 0; j < n; ++j)
      for (uint32_t k = graph.offsets[j]; k < graph.offsets[j + 1]; ++k) {
        const uint32_t i = graph.targets[k];
        const auto row = graph.neighbours(i);
        const auto it = std::lower_bound(row.begin(), row.end(), static_cast<uint32_t>(j));
        maps.coef_in[k] = maps.coef[graph.offsets[i] + static_cast<uint32_t>(it - row.begin())];
      }
  }
  if (surfels.hasRadii()) {
    double sum = 0.0;
    for (std::size_t i = 0; i < n; ++i) sum += surfels.radius[i] * surfels.radius[i];
    if (sum > 0.0)
      for (std::size_t i = 0; i < n; ++i) maps.area[i] = surfels.radius[i] * surfels.radius[i] * n / sum;
  }
  return maps;
}

// Columns of M_i (3-vectors; their components along x_i do not count).
inline void localJacobian(const LocalMaps& maps, const SpherePoints& x, std::size_t i, Vec3& m1, Vec3& m2) {
  m1.setZero();
  m2.setZero();
  const SurfelGraph& g = *maps.graph;
  for (uint32_t k = g.offsets[i]; k < g.offsets[i + 1]; ++k) {
    const Vec3 d = x[g.targets[k]] - x[i];
    m1 += maps.coef[k].x() * d;
    m2 += maps.coef[k].y() * d;
  }
}

// q = 2 det M / |M|²_F: 1 for a conformal map, 0 degenerate, negative folded.
inline double conformality(const Vec3& x, const Vec3& m1, const Vec3& m2) {
  const double det = x.dot(m1.cross(m2));
  const double frob = tangentPart(m1, x).squaredNorm() + tangentPart(m2, x).squaredNorm();
  return frob > 0.0 ? 2.0 * det / frob : 0.0;
}

double conformalityAt(const LocalMaps& maps, const SpherePoints& x, std::size_t i) {
  Vec3 m1, m2;
  localJacobian(maps, x, i, m1, m2);
  return conformality(x[i], m1, m2);
}

// Signs of the local maps: counts of positive and negative active surfels.
std::pair<std::size_t, std::size_t> orientationCounts(const LocalMaps& maps, const SpherePoints& x) {
  std::size_t positive = 0, negative = 0;
#pragma omp parallel for schedule(static) reduction(+ : positive, negative) if (x.size() >= kParallelMin)
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (!maps.active[i]) continue;
    const double q = conformalityAt(maps, x, i);
    if (q > 0.0) ++positive;
    if (q < 0.0) ++negative;
  }
  return {positive, negative};
}

// Surfels that are folded or degenerate (q ≤ q_min) with the positive orientation taken as right.
std::vector<uint8_t> badMask(const LocalMaps& maps, const SpherePoints& x, double q_min) {
  std::vector<uint8_t> bad(x.size(), 0);
#pragma omp parallel for schedule(static) if (x.size() >= kParallelMin)
  for (std::size_t i = 0; i < x.size(); ++i)
    bad[i] = maps.active[i] && !(conformalityAt(maps, x, i) > q_min);
  return bad;
}

void mirror(SpherePoints& x) {
  for (Vec3& p : x) p.x() = -p.x();
}

// ---- The pair loop of the relative stress, in vectors ----
//
// One block of points against one reference at a time, the points held as separate arrays so
// that L of them go through the loop together (GCC vector extensions; L = 8, 4 or 2 as the CPU
// has AVX-512, AVX2 or only SSE2). Each lane repeats the same operations, masked pairs
// contribute exact zeros, a point's sums run over the references in order, and the sums over
// the block's points (the energy, a free reference's gradient) in the fixed order of Partials:
// the results are the same on every CPU.
#define SW_INLINE [[gnu::always_inline]] inline

template <std::size_t L>
struct VectorTypes;
#define SW_VECTOR_TYPES(L)                                                                     \
  template <>                                                                                  \
  struct VectorTypes<L> {                                                                      \
    typedef double V __attribute__((vector_size(8 * L)));                                      \
    typedef long long Mask __attribute__((vector_size(8 * L))); /* comparisons: all ones or 0 */ \
    typedef float F __attribute__((vector_size(4 * L)));                                       \
  };
SW_VECTOR_TYPES(2)
SW_VECTOR_TYPES(4)
SW_VECTOR_TYPES(8)
#undef SW_VECTOR_TYPES

template <std::size_t L>
struct Lanes {
  using V = typename VectorTypes<L>::V;
  using Mask = typename VectorTypes<L>::Mask;
  using F = typename VectorTypes<L>::F;
  SW_INLINE static V load(const double* p) {
    V v;
    std::memcpy(&v, p, sizeof v);
    return v;
  }
  SW_INLINE static void store(double* p, V v) { std::memcpy(p, &v, sizeof v); }
  SW_INLINE static V loadFloats(const float* p) {
    F f;
    std::memcpy(&f, p, sizeof f);
    return __builtin_convertvector(f, V);
  }
  SW_INLINE static V splat(double x) { return V{} + x; }
  SW_INLINE static V select(Mask m, V a, V b) { return m ? a : b; }
  // Through an array: GCC makes one vector square root of this loop, not of one over v[l].
  SW_INLINE static V sqrt(V v) {
    double a[L];
    std::memcpy(a, &v, sizeof v);
    for (std::size_t l = 0; l < L; ++l) a[l] = std::sqrt(a[l]);
    std::memcpy(&v, a, sizeof v);
    return v;
  }
  // arcFromSinCos, lane by lane.
  SW_INLINE static V arc(V s, V c) {
    const V zero{};
    const V ac = select(c < zero, -c, c);
    const V num = select(ac < s, ac, s), den = select(s < ac, ac, s);
    const Mask mid = num > 0.66 * den;
    const Mask some = den > zero;
    V top = select(mid, num - den, num), bottom = select(mid, num + den, den);
    top = select(some, top, zero);
    bottom = select(some, bottom, splat(1.0));
    const V t = top / bottom;
    const V z = t * t;
    const V p = (((kAtanP[0] * z + kAtanP[1]) * z + kAtanP[2]) * z + kAtanP[3]) * z + kAtanP[4];
    const V q = ((((z + kAtanQ[0]) * z + kAtanQ[1]) * z + kAtanQ[2]) * z + kAtanQ[3]) * z + kAtanQ[4];
    const V base = select(mid, splat(std::numbers::pi / 4), zero);
    V a = base + t + t * z * p / q;
    a = select(s > ac, std::numbers::pi / 2 - a, a);
    return select(c < zero, std::numbers::pi - a, a);
  }
};

constexpr std::size_t kMaxLanes = 8;

// Sums over a block in one order on every CPU: four partial sums, the k-th term going to
// partial k mod 4 in ascending k, combined as (p0 + p1) + (p2 + p3). A vector of L lanes holds
// the terms k .. k + L − 1 (k a multiple of L, the loop a multiple of 8 long).
template <std::size_t L>
struct Partials;
template <>
struct Partials<4> {
  using V = VectorTypes<4>::V;
  V acc{};
  SW_INLINE void add(V v, std::size_t) { acc += v; }
  SW_INLINE double total() const { return (acc[0] + acc[1]) + (acc[2] + acc[3]); }
};
template <>
struct Partials<8> {
  using V = VectorTypes<8>::V;
  VectorTypes<4>::V acc{};
  SW_INLINE void add(V v, std::size_t) {
    acc += __builtin_shufflevector(v, v, 0, 1, 2, 3);
    acc += __builtin_shufflevector(v, v, 4, 5, 6, 7);
  }
  SW_INLINE double total() const { return (acc[0] + acc[1]) + (acc[2] + acc[3]); }
};
template <>
struct Partials<2> {
  using V = VectorTypes<2>::V;
  V low{}, high{};  // partials 0, 1 and 2, 3
  SW_INLINE void add(V v, std::size_t k) {
    if (k & 2)
      high += v;
    else
      low += v;
  }
  SW_INLINE double total() const { return (low[0] + low[1]) + (high[0] + high[1]); }
};

struct StressBlock {
  std::size_t len = 0;  // points; the lanes up to a multiple of kMaxLanes are padding with allow = 0
  // The block's points, their tangent bases, and 1 / 0 masks: free, and (all ones) any point.
  alignas(64) double px[kStressBlock], py[kStressBlock], pz[kStressBlock];
  alignas(64) double e1x[kStressBlock], e1y[kStressBlock], e1z[kStressBlock];
  alignas(64) double e2x[kStressBlock], e2y[kStressBlock], e2z[kStressBlock];
  alignas(64) double is_free[kStressBlock], ones[kStressBlock];
  // Per point: gradient (g0, g1) and Gauss–Newton block (h0, h1, h2) in its tangent basis.
  alignas(64) double g0[kStressBlock], g1[kStressBlock], h0[kStressBlock], h1[kStressBlock], h2[kStressBlock];
  // The reference row and the pair weights, gathered when the block's points are not
  // consecutive (or when the padding lanes would read past the end of a row).
  alignas(64) float delta[kStressBlock], weight[kStressBlock];
  std::vector<int32_t> ref_slot;  // reference → its position in the block, or −1
};
static_assert(kStressBlock % kMaxLanes == 0);

// The pairs of one reference r at xr with the block's points (allow = 0: pair skipped). Adds the
// block's energy to e; with kGradient the points' tangent sums too, and with
// kReferenceFree the reference's gradient and Hessian sums (ref[0..2], ref[3..8]).
template <std::size_t L, bool kGradient, bool kReferenceFree>
SW_INLINE void stressPairsIn(StressBlock& s, const Vec3& xr, const float* delta_row, const float* weight_row,
                             double inv_scale, const double* allow, double& e, double* ref) {
  using W = Lanes<L>;
  using V = typename W::V;
  using Mask = typename W::Mask;
  const double rx = xr.x(), ry = xr.y(), rz = xr.z();
  const V zero{};
  const std::size_t end = (s.len + kMaxLanes - 1) / kMaxLanes * kMaxLanes;
  Partials<L> energy, ref_grad[3], ref_hess[6];
  for (std::size_t k = 0; k < end; k += L) {
    const V jx = W::load(s.px + k), jy = W::load(s.py + k), jz = W::load(s.pz + k);
    // The operation order of Eigen's dot, cross and norm, which the scalar loop used.
    const V c = rx * jx + ry * jy + rz * jz;
    const V cx = ry * jz - rz * jy, cy = rz * jx - rx * jz, cz = rx * jy - ry * jx;
    const V sn = W::sqrt(cx * cx + cy * cy + cz * cz);
    const V delta = W::loadFloats(delta_row + k) * inv_scale;
    const V w = W::loadFloats(weight_row + k);
    // Every mask straight from one comparison (of values selected by the previous mask): GCC
    // lowers a & of masks, and a comparison by !=, lane by lane.
    const Mask pair = W::select(W::load(allow + k) > zero, delta, zero) > zero;  // allow is 0 or 1
    const V res = W::select(pair, W::arc(sn, c) - delta, zero);  // finite
    energy.add(W::select(pair, w * res * res, zero), k);
    if constexpr (kGradient) {
      const V sn_pair = W::select(pair, sn, zero);
      const Mask grad = sn_pair >= 1e-14;
      const V inv_s = 1.0 / W::select(grad, sn, W::splat(1.0));
      const V w2 = 2.0 * w;
      const Mask grad_j = W::select(W::load(s.is_free + k) > zero, sn_pair, zero) >= 1e-14;
      const V a = (rx * W::load(s.e1x + k) + ry * W::load(s.e1y + k) + rz * W::load(s.e1z + k)) * inv_s;
      const V b = (rx * W::load(s.e2x + k) + ry * W::load(s.e2y + k) + rz * W::load(s.e2z + k)) * inv_s;
      const V g0 = W::load(s.g0 + k), g1 = W::load(s.g1 + k);
      const V h0 = W::load(s.h0 + k), h1 = W::load(s.h1 + k), h2 = W::load(s.h2 + k);
      W::store(s.g0 + k, W::select(grad_j, g0 - w2 * res * a, g0));
      W::store(s.g1 + k, W::select(grad_j, g1 - w2 * res * b, g1));
      W::store(s.h0 + k, W::select(grad_j, h0 + w2 * a * a, h0));
      W::store(s.h1 + k, W::select(grad_j, h1 + w2 * a * b, h1));
      W::store(s.h2 + k, W::select(grad_j, h2 + w2 * b * b, h2));
      if constexpr (kReferenceFree) {
        // ∂d/∂x_r = −(x_j − c x_r) / s.
        const V tx = (jx - c * rx) * inv_s, ty = (jy - c * ry) * inv_s, tz = (jz - c * rz) * inv_s;
        const V wr = w2 * res;
        ref_grad[0].add(W::select(grad, wr * tx, zero), k);
        ref_grad[1].add(W::select(grad, wr * ty, zero), k);
        ref_grad[2].add(W::select(grad, wr * tz, zero), k);
        ref_hess[0].add(W::select(grad, w2 * tx * tx, zero), k);
        ref_hess[1].add(W::select(grad, w2 * tx * ty, zero), k);
        ref_hess[2].add(W::select(grad, w2 * tx * tz, zero), k);
        ref_hess[3].add(W::select(grad, w2 * ty * ty, zero), k);
        ref_hess[4].add(W::select(grad, w2 * ty * tz, zero), k);
        ref_hess[5].add(W::select(grad, w2 * tz * tz, zero), k);
      }
    }
  }
  e += energy.total();
  if constexpr (kGradient && kReferenceFree) {
    for (int m = 0; m < 3; ++m) ref[m] -= ref_grad[m].total();
    for (int m = 0; m < 6; ++m) ref[3 + m] += ref_hess[m].total();
  }
}

// One instance per instruction set, each compiled for it; the widest the CPU runs is taken.
template <bool kGradient, bool kReferenceFree>
void stressPairsSse2(StressBlock& s, const Vec3& xr, const float* delta_row, const float* weight_row, double inv_scale,
                     const double* allow, double& e, double* ref) {
  stressPairsIn<2, kGradient, kReferenceFree>(s, xr, delta_row, weight_row, inv_scale, allow, e, ref);
}
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define SW_STRESS_WIDE 1
template <bool kGradient, bool kReferenceFree>
[[gnu::target("avx2")]] void stressPairsAvx2(StressBlock& s, const Vec3& xr, const float* delta_row,
                                             const float* weight_row, double inv_scale, const double* allow, double& e,
                                             double* ref) {
  stressPairsIn<4, kGradient, kReferenceFree>(s, xr, delta_row, weight_row, inv_scale, allow, e, ref);
}
template <bool kGradient, bool kReferenceFree>
[[gnu::target("avx512f,avx512dq")]] void stressPairsAvx512(StressBlock& s, const Vec3& xr, const float* delta_row,
                                                  const float* weight_row, double inv_scale, const double* allow,
                                                  double& e, double* ref) {
  stressPairsIn<8, kGradient, kReferenceFree>(s, xr, delta_row, weight_row, inv_scale, allow, e, ref);
}
#endif

// The widest instance the CPU runs, or a narrower one that SURFELWAVE_SIMD names (sse2, avx2,
// avx512: to compare them, as a test does), chosen once.
[[maybe_unused]] int stressVectorWidth() {
  static const int width = [] {
    int widest = 2;
#ifdef SW_STRESS_WIDE
    if (__builtin_cpu_supports("avx2")) widest = 4;
    if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq")) widest = 8;
#endif
    const char* name = std::getenv("SURFELWAVE_SIMD");
    const std::string asked = name ? name : "";
    const int width = asked == "sse2" ? 2 : asked == "avx2" ? 4 : widest;
    return std::min(width, widest);
  }();
  return width;
}

template <bool kGradient, bool kReferenceFree>
void stressPairs(StressBlock& s, const Vec3& xr, const float* delta_row, const float* weight_row, double inv_scale,
                 const double* allow, double& e, double* ref) {
#ifdef SW_STRESS_WIDE
  const int width = stressVectorWidth();
  if (width == 8) return stressPairsAvx512<kGradient, kReferenceFree>(s, xr, delta_row, weight_row, inv_scale, allow, e, ref);
  if (width == 4) return stressPairsAvx2<kGradient, kReferenceFree>(s, xr, delta_row, weight_row, inv_scale, allow, e, ref);
#endif
  stressPairsSse2<kGradient, kReferenceFree>(s, xr, delta_row, weight_row, inv_scale, allow, e, ref);
}

// ---- The objective of step 2 (and of the repair) over a set of free points ----

enum class Penalty { kBarrier, kUntangle };

class Objective {
 public:
  Objective(const LocalMaps& maps, const ReferenceSet& refs, double scale, double barrier_weight)
      : maps_(maps), refs_(refs), barrier_weight_(barrier_weight) {
    n_ = maps.graph->vertexCount();
    refs_count_ = refs.indices.size();
    setScale(scale);
    q_.assign(n_, 1.0);
    slope_.assign(n_, 0.0);
    curv_.assign(n_, 0.0);
    dq1_.assign(n_, Vec3::Zero());
    dq2_.assign(n_, Vec3::Zero());
    dqx_.assign(n_, Vec3::Zero());
    self_dq_.assign(n_, Vec3::Zero());
    basis1_.assign(n_, Vec3::Zero());
    basis2_.assign(n_, Vec3::Zero());
    g2_.assign(n_, Vec2::Zero());
    h2_.assign(n_, Vec3::Zero());
    is_free_.assign(n_, 0);
    slot_.assign(n_, -1);
    sdot_.assign(n_, 0.0);
    ref_of_.assign(n_, -1);
    for (std::size_t t = 0; t < refs_count_; ++t) ref_of_[refs.indices[t]] = static_cast<int32_t>(t);
  }

  // δ = g / scale: the normaliser and the pair weights.
  void setScale(double scale) {
    inv_scale_ = 1.0 / scale;
    // Normaliser Σ w δ² over all pairs (fixed, so energies of different free sets compare).
    const double z = sum_(n_, [&](std::size_t j) {
      double s = 0.0;
      for (std::size_t t = 0; t < refs_count_; ++t) {
        const double delta = refs_.row(t)[j] * inv_scale_;
        if (delta > 0.0) s += delta * delta * pairWeight(delta);
      }
      return s;
    });
    stress_norm_ = z > 0.0 ? 1.0 / z : 0.0;
    // The pair weights, once (a division less per pair in the hot loop).
    weight_.resize(refs_count_ * n_);
#pragma omp parallel for schedule(static) if (refs_count_ * n_ >= kParallelMin * 16)
    for (std::size_t t = 0; t < refs_count_; ++t)
      for (std::size_t j = 0; j < n_; ++j)
        weight_[t * n_ + j] = static_cast<float>(pairWeight(refs_.row(t)[j] * inv_scale_));
  }

  static double pairWeight(double delta) {
    const double d = std::max(delta, kDeltaMin);
    return 1.0 / (d * d);
  }

  void setFree(const std::vector<uint32_t>& free) {
    free_ = free;
    std::fill(is_free_.begin(), is_free_.end(), 0);
    std::fill(slot_.begin(), slot_.end(), -1);
    for (std::size_t k = 0; k < free_.size(); ++k) {
      is_free_[free_[k]] = 1;
      slot_[free_[k]] = static_cast<int32_t>(k);
    }
    const SurfelGraph& g = *maps_.graph;
    std::vector<uint8_t> touched(n_, 0);
    for (uint32_t j : free_) {
      touched[j] = 1;
      for (uint32_t i : g.neighbours(j)) touched[i] = 1;
    }
    touched_.clear();
    for (std::size_t i = 0; i < n_; ++i)
      if (touched[i] && maps_.active[i]) touched_.push_back(static_cast<uint32_t>(i));
    free_refs_.clear();
    for (std::size_t t = 0; t < refs_count_; ++t)
      if (is_free_[refs_.indices[t]]) free_refs_.push_back(static_cast<uint32_t>(t));
    // Points whose pairs count: the free ones, or every point when a reference is free.
    pair_points_.clear();
    if (free_refs_.empty()) {
      pair_points_ = free_;
    } else {
      pair_points_.resize(n_);
      std::iota(pair_points_.begin(), pair_points_.end(), 0u);
    }
    const std::size_t blocks = (pair_points_.size() + kStressBlock - 1) / kStressBlock;
    block_ref_grad_.assign(blocks * refs_count_, Vec3::Zero());
    block_ref_hess_.assign(blocks * refs_count_, Eigen::Matrix3d::Zero());
    block_energy_.assign(blocks, 0.0);
  }
  const std::vector<uint32_t>& freePoints() const { return free_; }
  int32_t referenceOf(uint32_t i) const { return ref_of_[i]; }
  std::size_t referenceCount() const { return refs_count_; }
  uint32_t referencePoint(std::size_t t) const { return refs_.indices[t]; }
  const ReferenceSet& references() const { return refs_; }
  double scale() const { return 1.0 / inv_scale_; }

  void setPenalty(Penalty penalty) { penalty_ = penalty; }
  // Whether the stress counts (off: the penalty alone, O(E) per evaluation instead of O(n·N)).
  void setStress(bool on) { use_stress_ = on; }

  // Energy at x; +inf when the barrier is on and some touched surfel has q ≤ 0.
  double energy(const SpherePoints& x) { return evaluate(x, nullptr, nullptr); }
  // Energy, its Riemannian gradient at the free points (grad[k] for free_[k]) and a block-diagonal
  // preconditioner: precond[k] = the inverse of point k's 2×2 Gauss–Newton block, as a 3×3 map of
  // its tangent plane.
  double gradient(const SpherePoints& x, std::vector<Vec3>& grad, std::vector<Eigen::Matrix3d>& precond) {
    return evaluate(x, &grad, &precond);
  }

  // The smallest q over the touched surfels at the last evaluation.
  double minQ() const { return min_q_; }
  // q of every touched surfel at the last evaluation (size N; other entries stale).
  const std::vector<double>& lastConformalities() const { return q_; }
  const std::vector<uint32_t>& touched() const { return touched_; }
  // q of every touched surfel at x, into q (size N; other entries untouched).
  void conformalities(const SpherePoints& x, std::vector<double>& q) const {
#pragma omp parallel for schedule(static) if (touched_.size() >= kParallelMinLight)
    for (std::size_t k = 0; k < touched_.size(); ++k) q[touched_[k]] = conformalityAt(maps_, x, touched_[k]);
  }
  bool barrier() const { return penalty_ == Penalty::kBarrier; }

 private:
  // ∂q_i / ∂x_j at the CSR entry e (j → i), from the last gradient's ∂q_i / ∂m1, ∂m2.
  Vec3 dqIn(uint32_t e, uint32_t i) const { return maps_.coef_in[e].x() * dq1_[i] + maps_.coef_in[e].y() * dq2_[i]; }

  // Penalty value, first and second derivative in q.
  double penaltyValue(double q, double* slope, double* curv) const {
    *slope = 0.0;
    *curv = 0.0;
    if (penalty_ == Penalty::kBarrier) {
      const double l = std::log(q);
      *slope = barrier_weight_ * 2.0 * l / q;
      *curv = barrier_weight_ * 2.0 * (1.0 - l) / (q * q);
      return barrier_weight_ * l * l;
    }
    if (q >= kUntangleQ0) return 0.0;
    *slope = -kUntangleNu * 2.0 * (kUntangleQ0 - q);
    *curv = kUntangleNu * 2.0;
    return kUntangleNu * (kUntangleQ0 - q) * (kUntangleQ0 - q);
  }

  double evaluate(const SpherePoints& x, std::vector<Vec3>* grad, std::vector<Eigen::Matrix3d>* precond) {
    const SurfelGraph& g = *maps_.graph;
    const bool want = grad != nullptr;
    const double inv_n = 1.0 / static_cast<double>(n_);
    // Penalty over the touched surfels.
    double min_q = kInf;
#pragma omp parallel for schedule(static) reduction(min : min_q) if (touched_.size() >= kParallelMinLight)
    for (std::size_t k = 0; k < touched_.size(); ++k) {
      const uint32_t i = touched_[k];
      Vec3 m1, m2;
      localJacobian(maps_, x, i, m1, m2);
      const Vec3& xi = x[i];
      const double det = xi.dot(m1.cross(m2));
      const Vec3 p1 = tangentPart(m1, xi), p2 = tangentPart(m2, xi);
      const double frob = p1.squaredNorm() + p2.squaredNorm();
      const double q = frob > 0.0 ? 2.0 * det / frob : 0.0;
      q_[i] = q;
      min_q = std::min(min_q, q);
      if (!want) continue;
      if (frob <= 0.0 || (penalty_ == Penalty::kBarrier && q <= 0.0)) {
        slope_[i] = curv_[i] = 0.0;
        dq1_[i] = dq2_[i] = dqx_[i] = self_dq_[i] = Vec3::Zero();
        continue;
      }
      double slope, curv;
      penaltyValue(q, &slope, &curv);
      slope_[i] = slope * maps_.area[i] * inv_n;
      curv_[i] = curv * maps_.area[i] * inv_n;
      // ∂q = (2 / F)(∂D − (q / 2) ∂F), D = x·(m1 × m2), F = |P m1|² + |P m2|².
      const double c = 2.0 / frob;
      dq1_[i] = c * (m2.cross(xi) - q * p1);
      dq2_[i] = c * (xi.cross(m1) - q * p2);
      dqx_[i] = c * (m1.cross(m2) + q * (m1.dot(xi) * m1 + m2.dot(xi) * m2));
      // ∂q_i / ∂x_i; ∂q_i / ∂x_j is dqIn at the edge j → i, formed where it is read.
      self_dq_[i] = dqx_[i] + maps_.self[i].x() * dq1_[i] + maps_.self[i].y() * dq2_[i];
    }
    min_q_ = min_q;
    if (want) {
      // The surfels whose penalty has curvature: the only ones the CG products touch (the
      // untangling penalty is flat above q0, so after a prolongation most are not).
      curved_.clear();
      for (uint32_t i : touched_) {
        if (curv_[i] != 0.0) curved_.push_back(i);
        sdot_[i] = 0.0;
      }
    }
    if (penalty_ == Penalty::kBarrier && !(min_q > 0.0)) return kInf;
    double energy = sum_(touched_.size(), [&](std::size_t k) {
      const uint32_t i = touched_[k];
      double slope, curv;
      return maps_.area[i] * penaltyValue(q_[i], &slope, &curv);
    }) * inv_n;

    // Relative stress over the pairs with a free end.
    const std::size_t blocks = (pair_points_.size() + kStressBlock - 1) / kStressBlock;
    const double w_norm = stress_norm_;
    const bool stress = use_stress_ && refs_count_ > 0 && w_norm > 0.0;
    if (stress) {
      const bool parallel = pair_points_.size() * refs_count_ >= kParallelMin * 16;
      const std::size_t threads = parallel ? static_cast<std::size_t>(omp_get_max_threads()) : 1;
      while (stress_blocks_.size() < threads) {
        stress_blocks_.push_back(std::make_unique<StressBlock>());
        stress_blocks_.back()->ref_slot.assign(refs_count_, -1);
      }
#pragma omp parallel for schedule(dynamic, 1) if (parallel)
      for (std::size_t b = 0; b < blocks; ++b) {
        Vec3* ref_grad = block_ref_grad_.data() + b * refs_count_;
        Eigen::Matrix3d* ref_hess = block_ref_hess_.data() + b * refs_count_;
        const std::size_t begin = b * kStressBlock, end = std::min(pair_points_.size(), (b + 1) * kStressBlock);
        StressBlock& s = *stress_blocks_[omp_get_thread_num()];
        const std::size_t len = end - begin;
        const uint32_t* points = pair_points_.data() + begin;
        s.len = len;
        bool consecutive = true;
        const std::size_t padded = (len + kMaxLanes - 1) / kMaxLanes * kMaxLanes;
        for (std::size_t k = 0; k < padded; ++k) {
          const bool real = k < len;
          const uint32_t j = real ? points[k] : points[0];
          consecutive = consecutive && (!real || j == points[0] + k);
          s.px[k] = x[j].x();
          s.py[k] = x[j].y();
          s.pz[k] = x[j].z();
          s.is_free[k] = real && is_free_[j] ? 1.0 : 0.0;
          s.ones[k] = real ? 1.0 : 0.0;
          if (real && ref_of_[j] >= 0) s.ref_slot[ref_of_[j]] = static_cast<int32_t>(k);
          if (!want) continue;
          // The gradient and Gauss–Newton block in the tangent basis (e1, e2) of x_j, where the
          // unit tangent towards x_r has the coordinates (x_r·e1, x_r·e2) / s.
          Vec3 e1, e2;
          tangentBasis(x[j], e1, e2);
          if (real) {
            basis1_[j] = e1;
            basis2_[j] = e2;
          }
          s.e1x[k] = e1.x();
          s.e1y[k] = e1.y();
          s.e1z[k] = e1.z();
          s.e2x[k] = e2.x();
          s.e2y[k] = e2.y();
          s.e2z[k] = e2.z();
          s.g0[k] = s.g1[k] = s.h0[k] = s.h1[k] = s.h2[k] = 0.0;
        }
        // The padding lanes read past the block's last point: past the row's end, gather instead.
        if (consecutive && len < padded && points[0] + padded > n_) consecutive = false;
        double e = 0.0;
        // Reference-major, so that the inner loop runs over consecutive surfels of one row.
        for (std::size_t t = 0; t < refs_count_; ++t) {
          const uint32_t r = refs_.indices[t];
          const bool r_free = is_free_[r] != 0;
          const float* row = refs_.row(t);
          const float* weights = weight_.data() + t * n_;
          const float *delta_row = row + points[0], *weight_row = weights + points[0];
          if (!consecutive) {
            for (std::size_t k = 0; k < padded; ++k) {
              const uint32_t j = k < len ? points[k] : points[0];
              s.delta[k] = row[j];
              s.weight[k] = weights[j];
            }
            delta_row = s.delta;
            weight_row = s.weight;
          }
          // Pairs with a free end, other than the reference with itself.
          double* allow = r_free ? s.ones : s.is_free;
          const int32_t self = s.ref_slot[t];
          const double kept = self >= 0 ? allow[self] : 0.0;
          if (self >= 0) allow[self] = 0.0;
          double sums[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
          if (!want)
            stressPairs<false, false>(s, x[r], delta_row, weight_row, inv_scale_, allow, e, sums);
          else if (!r_free)
            stressPairs<true, false>(s, x[r], delta_row, weight_row, inv_scale_, allow, e, sums);
          else
            stressPairs<true, true>(s, x[r], delta_row, weight_row, inv_scale_, allow, e, sums);
          if (self >= 0) allow[self] = kept;
          if (want && r_free) {
            ref_grad[t] = Vec3(sums[0], sums[1], sums[2]);
            ref_hess[t] << sums[3], sums[4], sums[5], sums[4], sums[6], sums[7], sums[5], sums[7], sums[8];
          }
        }
        for (std::size_t k = 0; k < len; ++k) {
          const uint32_t j = points[k];
          if (ref_of_[j] >= 0) s.ref_slot[ref_of_[j]] = -1;
          if (!want) continue;
          g2_[j] = Vec2(s.g0[k], s.g1[k]);
          h2_[j] = Vec3(s.h0[k], s.h1[k], s.h2[k]);
        }
        block_energy_[b] = e;
      }
      double total = 0.0;
      for (std::size_t b = 0; b < blocks; ++b) total += block_energy_[b];
      energy += w_norm * total;
    }
    if (!want) return energy;

    grad->resize(free_.size());
    precond->resize(free_.size());
    coupled_.resize(free_.size());
    stress_block_.resize(free_.size());
#pragma omp parallel for schedule(static) if (free_.size() >= kParallelMinLight)
    for (std::size_t k = 0; k < free_.size(); ++k) {
      const uint32_t j = free_[k];
      Vec3 gj = Vec3::Zero();
      Eigen::Matrix3d hj = Eigen::Matrix3d::Zero();
      bool coupled = false;
      if (maps_.active[j]) {
        const Vec3& dq = self_dq_[j];
        gj += slope_[j] * dq;
        hj += curv_[j] * dq * dq.transpose();
        coupled = curv_[j] != 0.0;
      }
      for (uint32_t e = g.offsets[j]; e < g.offsets[j + 1]; ++e) {
        const uint32_t i = g.targets[e];
        // Flat penalties add exact zeros, which leave a sum from +0 unchanged: skipped.
        if (!maps_.active[i] || (slope_[i] == 0.0 && curv_[i] == 0.0)) continue;
        const Vec3 dq = dqIn(e, i);
        gj += slope_[i] * dq;
        hj += curv_[i] * dq * dq.transpose();
        coupled = coupled || curv_[i] != 0.0;
      }
      coupled_[k] = coupled;
      Eigen::Matrix3d hs = Eigen::Matrix3d::Zero();
      if (stress) {
        const Vec3& e1 = basis1_[j];
        const Vec3& e2 = basis2_[j];
        gj += w_norm * (g2_[j].x() * e1 + g2_[j].y() * e2);
        const Eigen::Vector3d& h = h2_[j];
        hs += w_norm * (h.x() * e1 * e1.transpose() + h.y() * (e1 * e2.transpose() + e2 * e1.transpose()) +
                        h.z() * e2 * e2.transpose());
        if (ref_of_[j] >= 0) {
          const std::size_t t = static_cast<std::size_t>(ref_of_[j]);
          for (std::size_t b = 0; b < blocks; ++b) {
            gj += w_norm * block_ref_grad_[b * refs_count_ + t];
            hs += w_norm * block_ref_hess_[b * refs_count_ + t];
          }
        }
      }
      hj += hs;
      const Vec3& xj = x[j];
      (*grad)[k] = tangentPart(gj, xj);
      // Inverse of the tangent block, regularised.
      Vec3 e1, e2;
      tangentBasis(xj, e1, e2);
      Eigen::Matrix<double, 3, 2> basis;
      basis << e1, e2;
      Eigen::Matrix2d h2 = basis.transpose() * hj * basis;
      const double reg = 1e-6 * h2.trace() + 1e-12;
      h2 += reg * Eigen::Matrix2d::Identity();
      (*precond)[k] = basis * h2.inverse() * basis.transpose();
      stress_block_[k] = hs + reg * Eigen::Matrix3d::Identity();
    }
    last_x_ = &x;
    return energy;
  }

  const LocalMaps& maps_;
  const ReferenceSet& refs_;
  double barrier_weight_;  // μ
  std::size_t n_ = 0, refs_count_ = 0;
  double inv_scale_ = 1.0, stress_norm_ = 0.0, min_q_ = 1.0;
  Penalty penalty_ = Penalty::kBarrier;
  bool use_stress_ = true;
  std::vector<uint32_t> free_, touched_, free_refs_, pair_points_;
  std::vector<uint8_t> is_free_;
  std::vector<int32_t> ref_of_;
  std::vector<double> q_, slope_, curv_, block_energy_;
  std::vector<float> weight_;  // refs × N, row-major like the reference rows
  std::vector<Vec3> dq1_, dq2_, dqx_, basis1_, basis2_, h2_, block_ref_grad_;
  std::vector<Vec3> self_dq_;  // ∂q_i/∂x_i per surfel i
  std::vector<Vec2> g2_;
  std::vector<Eigen::Matrix3d> block_ref_hess_, stress_block_;
  std::vector<std::unique_ptr<StressBlock>> stress_blocks_;  // one per thread
  std::vector<int32_t> slot_;
  std::vector<double> sdot_;
  std::vector<uint32_t> curved_;  // touched surfels with curv ≠ 0 at the last gradient
  std::vector<uint8_t> coupled_;  // per free point: a curved surfel among itself and its neighbours
  const SpherePoints* last_x_ = nullptr;
  BlockSum sum_;

 public:
  // The Gauss–Newton Hessian at the last gradient() point times v (both indexed like free_,
  // tangent vectors): stress blocks per point plus Σ_i curv_i ∇q_i ∇q_iᵀ over the stencils.
  void hessianTimes(const std::vector<Vec3>& v, std::vector<Vec3>& out) {
    const SurfelGraph& g = *maps_.graph;
    const SpherePoints& x = *last_x_;
#pragma omp parallel for schedule(static) if (curved_.size() >= kParallelMinLight)
    for (std::size_t k = 0; k < curved_.size(); ++k) {
      const uint32_t i = curved_[k];
      // ∇q_i · v = ∂q/∂x_i · v_i + ∂q/∂m1 · Σ_j ã_j,1 v_j + ∂q/∂m2 · Σ_j ã_j,2 v_j.
      Vec3 along1 = Vec3::Zero(), along2 = Vec3::Zero();
      for (uint32_t e = g.offsets[i]; e < g.offsets[i + 1]; ++e) {
        const int32_t f = slot_[g.targets[e]];
        if (f < 0) continue;
        along1 += maps_.coef[e].x() * v[f];
        along2 += maps_.coef[e].y() * v[f];
      }
      double s = dq1_[i].dot(along1) + dq2_[i].dot(along2);
      if (slot_[i] >= 0) s += self_dq_[i].dot(v[slot_[i]]);
      sdot_[i] = curv_[i] * s;
    }
    out.resize(free_.size());
#pragma omp parallel for schedule(static) if (free_.size() >= kParallelMinLight)
    for (std::size_t k = 0; k < free_.size(); ++k) {
      const uint32_t j = free_[k];
      Vec3 r = stress_block_[k] * v[k];
      if (!coupled_[k]) {  // no curved surfel in its stencils: every term below would be skipped
        out[k] = tangentPart(r, x[j]);
        continue;
      }
      if (maps_.active[j] && sdot_[j] != 0.0) r += sdot_[j] * self_dq_[j];
      for (uint32_t e = g.offsets[j]; e < g.offsets[j + 1]; ++e) {
        const uint32_t i = g.targets[e];
        if (!maps_.active[i] || sdot_[i] == 0.0) continue;
        r += sdot_[i] * dqIn(e, i);
      }
      out[k] = tangentPart(r, x[j]);
    }
  }
};

// ---- Riemannian L-BFGS, block-Jacobi preconditioned, with a feasibility-keeping line search ----

struct MinimizeResult {
  int iterations = 0;
  double energy = 0.0;
};

struct Minimizer {
  const SurfelGraph* graph = nullptr;
  int cg_iterations = 50;

  // Minimises the objective over its free points of x, at most max_iterations Newton steps;
  // stops early when `done` says so (checked after each accepted step) or when the energy has
  // fallen by less than a relative `stall` over ten steps.
  template <class Done>
  MinimizeResult run(Objective& objective, SpherePoints& x, int max_iterations, double stall, Done&& done) {
    const std::vector<uint32_t>& free = objective.freePoints();
    const std::size_t m = free.size();
    MinimizeResult result;
    if (m == 0) return result;
    grad.resize(m);
    grad_new.resize(m);
    dir.resize(m);
    damped.resize(m);
    step.assign(m, 1.0);
    halve.assign(m, 0);
    q_new.assign(x.size(), 1.0);
    slot_of.assign(x.size(), -1);
    for (std::size_t k = 0; k < m; ++k) slot_of[free[k]] = static_cast<int32_t>(k);
    trial = x;
    double energy = objective.gradient(x, grad, precond);
    result.energy = energy;
    if (!std::isfinite(energy)) return result;
    history.clear();
    for (int it = 0; it < max_iterations; ++it) {
      newtonDirection(objective, m);
      // Per-point step factors: a point's move is halved while a surfel whose map it enters
      // would fold or lose more than 3/4 of its conformality q (fraction to the boundary).
      for (std::size_t k = 0; k < m; ++k) step[k] = std::min(1.0, kMaxStepRad / std::max(dir[k].norm(), 1e-300));
      // q at x is that of the last evaluation (at x, or at the trial that became x).
      const std::vector<double>& q_old = objective.lastConformalities();
      for (int round = 0; round < 30 && objective.barrier(); ++round) {
        for (std::size_t k = 0; k < m; ++k) trial[free[k]] = (x[free[k]] + step[k] * dir[k]).normalized();
        objective.conformalities(trial, q_new);
        bool any = false;
        for (uint32_t i : objective.touched()) {
          if (q_new[i] > kKeepFraction * q_old[i]) continue;
          any = true;
          if (slot_of[i] >= 0) halve[slot_of[i]] = 1;
          for (uint32_t j : graph->neighbours(i))
            if (slot_of[j] >= 0) halve[slot_of[j]] = 1;
        }
        if (!any) break;
        for (std::size_t k = 0; k < m; ++k)
          if (halve[k]) {
            step[k] = round == 29 ? 0.0 : 0.5 * step[k];
            halve[k] = 0;
          }
      }
      for (std::size_t k = 0; k < m; ++k) damped[k] = step[k] * dir[k];
      const double slope = dot(grad, damped);
      if (!(slope < 0.0)) break;
      // Backtracking (Armijo); the gradient is taken at each trial, as the first one usually holds.
      double alpha = 1.0, new_energy = kInf;
      bool accepted = false;
      for (int back = 0; back < 30 && !accepted; ++back, alpha *= 0.5) {
        for (std::size_t k = 0; k < m; ++k) trial[free[k]] = (x[free[k]] + alpha * damped[k]).normalized();
        new_energy = objective.gradient(trial, grad_new, precond_new);
        accepted = new_energy <= energy + 1e-4 * alpha * slope;
      }
      if (!accepted) {
        objective.gradient(x, grad, precond);  // restores the state at x
        break;
      }
      for (std::size_t k = 0; k < m; ++k) x[free[k]] = trial[free[k]];
      std::swap(grad, grad_new);
      std::swap(precond, precond_new);
      energy = new_energy;
      result.iterations = it + 1;
      result.energy = energy;
      ++total_steps;
      history.push_back(energy);
      if (done()) break;
      if (history.size() > 10) {
        const double old = history[history.size() - 11];
        if (old - energy <= stall * std::abs(old)) break;
      }
    }
    return result;
  }

  // Inexact Newton: block-Jacobi preconditioned CG on H d = −g (Gauss–Newton H, PSD).
  void newtonDirection(Objective& objective, std::size_t m) {
    cg_r.resize(m);
    cg_z.resize(m);
    cg_p.resize(m);
    cg_hp.resize(m);
    for (std::size_t k = 0; k < m; ++k) {
      dir[k].setZero();
      cg_r[k] = -grad[k];
      cg_z[k] = precond[k] * cg_r[k];
      cg_p[k] = cg_z[k];
    }
    double rz = dot(cg_r, cg_z);
    const double r0 = std::sqrt(dot(cg_r, cg_r));
    const double tol = std::min(0.5, std::sqrt(r0)) * r0;
    for (int it = 0; it < cg_iterations; ++it) {
      objective.hessianTimes(cg_p, cg_hp);
      const double php = dot(cg_p, cg_hp);
      if (!(php > 0.0)) break;
      const double a = rz / php;
      axpy(a, cg_p, dir);
      axpy(-a, cg_hp, cg_r);
      if (std::sqrt(dot(cg_r, cg_r)) < tol) break;
      for (std::size_t k = 0; k < m; ++k) cg_z[k] = precond[k] * cg_r[k];
      const double rz_new = dot(cg_r, cg_z);
      const double beta = rz_new / rz;
      rz = rz_new;
      for (std::size_t k = 0; k < m; ++k) cg_p[k] = cg_z[k] + beta * cg_p[k];
    }
    if (!(dot(dir, grad) < 0.0))
      for (std::size_t k = 0; k < m; ++k) dir[k] = precond[k] * (-grad[k]);
  }

  double dot(const std::vector<Vec3>& a, const std::vector<Vec3>& b) {
    return sum(a.size(), [&](std::size_t k) { return a[k].dot(b[k]); });
  }
  static void axpy(double a, const std::vector<Vec3>& x, std::vector<Vec3>& y) {
    for (std::size_t k = 0; k < y.size(); ++k) y[k] += a * x[k];
  }

  std::vector<Vec3> grad, grad_new, dir, damped, cg_r, cg_z, cg_p, cg_hp;
  std::vector<Eigen::Matrix3d> precond, precond_new;
  std::vector<double> step, q_new, history;
  std::vector<uint8_t> halve;
  std::vector<int32_t> slot_of;
  SpherePoints trial;
  BlockSum sum;
  int total_steps = 0;  // accepted Newton steps over every run
};

// ---- Step 1: harmonic start ----

// Edge weight of the graph Laplacian: 1 / length².
double laplacianWeight(double length, double floor) { return 1.0 / std::max(length * length, floor); }

// Solves L_ff z = −L_fp z_p over the free vertices `free` (slot[free[k]] == k, −1 for every
// other vertex), for the coordinates of `value` (pinned entries read, free entries written).
template <int Dims>
bool solveHarmonic(const SurfelGraph& graph, const std::vector<int32_t>& slot, const std::vector<uint32_t>& free,
                   std::vector<Eigen::Matrix<double, Dims, 1>>& value, double weight_floor) {
  using Block = Eigen::Matrix<double, Eigen::Dynamic, Dims>;
  const std::size_t m = free.size();
  if (m == 0) return true;
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(m * 12);
  Block rhs = Block::Zero(static_cast<Eigen::Index>(m), Dims);
  for (std::size_t f = 0; f < m; ++f) {
    const uint32_t i = free[f];
    double diagonal = 0.0;
    for (uint32_t k = graph.offsets[i]; k < graph.offsets[i + 1]; ++k) {
      const uint32_t j = graph.targets[k];
      const double w = laplacianWeight(graph.weights[k], weight_floor);
      diagonal += w;
      if (slot[j] >= 0) {
        triplets.emplace_back(static_cast<int>(f), slot[j], -w);
      } else {
        rhs.row(static_cast<Eigen::Index>(f)) += w * value[j].transpose();
      }
    }
    triplets.emplace_back(static_cast<int>(f), static_cast<int>(f), diagonal);
  }
  Eigen::SparseMatrix<double> a(static_cast<Eigen::Index>(m), static_cast<Eigen::Index>(m));
  a.setFromTriplets(triplets.begin(), triplets.end());
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(a);
  if (solver.info() != Eigen::Success) return false;
  const Block z = solver.solve(rhs);
  if (solver.info() != Eigen::Success || !z.allFinite()) return false;
  for (std::size_t f = 0; f < m; ++f) value[free[f]] = z.row(static_cast<Eigen::Index>(f)).transpose();
  return true;
}

double medianEdge(const SurfelGraph& graph) {
  std::vector<double> w(graph.weights.begin(), graph.weights.end());
  if (w.empty()) return 1.0;
  std::nth_element(w.begin(), w.begin() + w.size() / 2, w.end());
  return w[w.size() / 2] > 0.0 ? w[w.size() / 2] : 1.0;
}

// The surfel with the least eccentricity over the reference rows (a central point of the body).
uint32_t centralSurfel(const ReferenceSet& refs, std::size_t n) {
  if (refs.indices.empty()) return 0;
  uint32_t best = 0;
  double best_ecc = kInf;
  for (std::size_t j = 0; j < n; ++j) {
    double ecc = 0.0;
    for (std::size_t t = 0; t < refs.indices.size(); ++t) ecc = std::max(ecc, static_cast<double>(refs.row(t)[j]));
    if (ecc < best_ecc) {
      best_ecc = ecc;
      best = static_cast<uint32_t>(j);
    }
  }
  return best;
}

// Möbius transformation of the unit sphere that takes the point a of the open ball to 0.
Vec3 mobius(const Vec3& x, const Vec3& a) {
  const double a2 = a.squaredNorm();
  const Vec3 num = (1.0 - a2) * (x - a) - (x - a).squaredNorm() * a;
  const double den = 1.0 - 2.0 * a.dot(x) + a2 * x.squaredNorm();
  return (num / den).normalized();
}

// Moves the area centroid to the centre by Möbius transformations (orientation preserved).
void centreByMobius(const LocalMaps& maps, SpherePoints& x) {
  BlockSum sum;
  const std::size_t n = x.size();
  for (int it = 0; it < 200; ++it) {
    Vec3 c;
    for (int d = 0; d < 3; ++d) c[d] = sum(n, [&](std::size_t i) { return maps.area[i] * x[i][d]; }) / static_cast<double>(n);
    if (c.norm() < 1e-7) break;
    if (c.norm() > 0.9) c *= 0.9 / c.norm();
#pragma omp parallel for schedule(static) if (n >= kParallelMin)
    for (std::size_t i = 0; i < n; ++i) x[i] = mobius(x[i], c);
  }
}

// The plane problem of step 1: a cap about a central surfel pinned by its inverted polar chart,
// the rest harmonic; solve() maps it to the sphere by inverse stereographic projection.
class HarmonicStart {
 public:
  HarmonicStart(const SurfelSet& surfels, const SurfelGraph& graph, const ReferenceSet& refs) : graph_(graph) {
    const std::size_t n = graph.vertexCount();
    pole_ = centralSurfel(refs, n);
    DijkstraSolver solver(graph);
    const std::span<const double> run = solver.run(pole_);
    const std::vector<double> dist(run.begin(), run.end());
    // The cap: the K surfels nearest to the pole (ties by index).
    const std::size_t cap = std::clamp<std::size_t>(n / 200, 12, 400);
    std::vector<uint32_t> order(n);
    std::iota(order.begin(), order.end(), 0u);
    std::partial_sort(order.begin(), order.begin() + std::min(cap + 1, n), order.end(),
                      [&](uint32_t a, uint32_t b) { return dist[a] != dist[b] ? dist[a] < dist[b] : a < b; });
    const double r_cap = dist[order[std::min(cap, n - 1)]];
    Vec3 e1, e2;
    tangentBasis(surfels.normal[pole_], e1, e2);
    plane_.assign(n, Eigen::Vector2d::Zero());
    slot_.assign(n, 0);
    double far = 1.0;
    for (std::size_t k = 0; k < cap; ++k) {
      const uint32_t i = order[k];
      slot_[i] = -1;
      if (i == pole_) continue;
      const Vec3 d = surfels.position[i] - surfels.position[pole_];
      const double phi = std::atan2(d.dot(e2), d.dot(e1));
      const double radius = r_cap / std::max(dist[i], 1e-12 * r_cap);
      far = std::max(far, radius);
      plane_[i] = radius * Eigen::Vector2d(std::cos(phi), std::sin(phi));
    }
    plane_[pole_] = Eigen::Vector2d(2.0 * far, 0.0);
    for (std::size_t i = 0; i < n; ++i)
      if (slot_[i] >= 0) {
        slot_[i] = static_cast<int32_t>(free_.size());
        free_.push_back(static_cast<uint32_t>(i));
      }
    const double edge = medianEdge(graph);
    floor_ = 1e-6 * edge * edge;
  }

  // Empty when the system cannot be solved.
  SpherePoints solve() {
    if (!solveHarmonic<2>(graph_, slot_, free_, plane_, floor_)) return {};
    SpherePoints x(plane_.size());
    for (std::size_t i = 0; i < plane_.size(); ++i) {
      const double r2 = plane_[i].squaredNorm();
      x[i] = Vec3(2.0 * plane_[i].x(), 2.0 * plane_[i].y(), r2 - 1.0) / (r2 + 1.0);
    }
    x[pole_] = Vec3::UnitZ();
    return x;
  }

 private:
  const SurfelGraph& graph_;
  uint32_t pole_ = 0;
  std::vector<Eigen::Vector2d> plane_;
  std::vector<int32_t> slot_;
  std::vector<uint32_t> free_;
  double floor_ = 0.0;
};

// ---- Smoothing that keeps the orientation (smoothSphereMap) ----

// Jacobi sweeps x_i ← (x_i + Σ_j w_ij x_j) / |…| (halfway to the affine fit below), each undone
// where it would leave a surfel folded or degenerate (q ≤ 0) that was not: such a surfel and its
// graph neighbours keep their positions, which can fold another, so the check repeats around what
// was undone until nothing folds. Returns the number of moves undone.
std::size_t smoothKeepingOrientation(const SurfelSet& surfels, const LocalMaps& maps, int sweeps, SpherePoints& x) {
  const SurfelGraph& graph = *maps.graph;
  const std::size_t n = x.size();
  // The value at p_i of the least-squares affine fit x_j ≈ c + M a_j over the neighbours (a_j the
  // tangent-plane offsets p_j − p_i) is a fixed combination Σ_j w_ij x_j: w_ij = 1/m − (a_j − ā)ᵀ C⁻¹ ā
  // with C = Σ (a_j − ā)(a_j − ā)ᵀ. It reproduces maps linear in the tangent plane, which the
  // mean of the neighbours does not where they are unevenly spread (it then roughens a smooth map).
  std::vector<double> weight(graph.targets.size());
#pragma omp parallel for schedule(static) if (n >= kParallelMin)
  for (std::size_t i = 0; i < n; ++i) {
    const uint32_t begin = graph.offsets[i], end = graph.offsets[i + 1];
    if (begin == end) continue;
    const double m = static_cast<double>(end - begin);
    Vec3 e1, e2;
    tangentBasis(surfels.normal[i], e1, e2);
    auto offset = [&](uint32_t k) { return tangentOffset(surfels, i, graph.targets[k], e1, e2); };
    Vec2 mean = Vec2::Zero();
    for (uint32_t k = begin; k < end; ++k) mean += offset(k) / m;
    Eigen::Matrix2d spread = Eigen::Matrix2d::Zero();
    for (uint32_t k = begin; k < end; ++k) spread += (offset(k) - mean) * (offset(k) - mean).transpose();
    const double det = spread.determinant(), trace = spread.trace();
    const Vec2 pull = trace > 0.0 && det > 1e-8 * trace * trace ? Vec2(spread.inverse() * mean) : Vec2::Zero();
    for (uint32_t k = begin; k < end; ++k) weight[k] = 1.0 / m - (offset(k) - mean).dot(pull);
  }
  SpherePoints y(n);
  std::vector<uint32_t> check(n), next;
  std::vector<uint8_t> bad(n);
  std::vector<uint32_t> stamp(n, 0);  // the round (from 1) of its last visit: never cleared
  uint32_t round = 0;
  std::size_t undone = 0;
  for (int sweep = 0; sweep < sweeps; ++sweep) {
#pragma omp parallel for schedule(static) if (n >= kParallelMin)
    for (std::size_t i = 0; i < n; ++i) {
      Vec3 fit = Vec3::Zero();
      for (uint32_t k = graph.offsets[i]; k < graph.offsets[i + 1]; ++k) fit += weight[k] * x[graph.targets[k]];
      const Vec3 moved = x[i] + fit;
      y[i] = moved.squaredNorm() > 0.0 ? moved.normalized() : x[i];
    }
    check.resize(n);
    std::iota(check.begin(), check.end(), 0u);
    while (!check.empty()) {
#pragma omp parallel for schedule(static) if (check.size() >= kParallelMin)
      for (std::size_t c = 0; c < check.size(); ++c) {
        const uint32_t i = check[c];
        bad[c] = maps.active[i] && !(conformalityAt(maps, y, i) > 0.0);
      }
      // Undo the bad surfels and their neighbours, then check around them again.
      ++round;
      next.clear();
      auto visit = [&](uint32_t j) {
        if (stamp[j] == round) return;
        stamp[j] = round;
        next.push_back(j);
      };
      std::size_t undone_now = 0;
      for (std::size_t c = 0; c < check.size(); ++c) {
        if (!bad[c]) continue;
        const uint32_t i = check[c];
        auto undo = [&](uint32_t j) {
          if (y[j] == x[j]) return;
          y[j] = x[j];
          ++undone_now;
          visit(j);
          for (uint32_t l : graph.neighbours(j)) visit(l);
        };
        undo(i);
        for (uint32_t j : graph.neighbours(i)) undo(j);
      }
      undone += undone_now;
      // Nothing undone: whatever is still bad was bad before the sweep, with its neighbourhood.
      if (undone_now == 0) break;
      check.swap(next);  // in any order: what a round undoes is a union, the same in any order
    }
    std::swap(x, y);
  }
  return undone;
}

}  // namespace

std::size_t smoothSphereMap(const SurfelSet& surfels, const SurfelGraph& graph, int sweeps, SpherePoints& sphere) {
  if (sweeps <= 0 || sphere.size() != graph.vertexCount() || surfels.size() != sphere.size() || !surfels.hasNormals())
    return 0;
  const LocalMaps maps = buildLocalMaps(surfels, graph, false);
  // A map mirrored as a whole is no fold: smooth it in the orientation of its majority.
  const auto [positive, negative] = orientationCounts(maps, sphere);
  if (negative > positive) mirror(sphere);
  const std::size_t undone = smoothKeepingOrientation(surfels, maps, sweeps, sphere);
  if (negative > positive) mirror(sphere);
  return undone;
}

namespace {

// ---- Step 3: local repair ----

std::vector<uint32_t> dilate(const SurfelGraph& graph, std::vector<uint8_t> mask, int rings) {
  for (int r = 0; r < rings; ++r) {
    std::vector<uint8_t> next = mask;
    for (std::size_t i = 0; i < mask.size(); ++i)
      if (mask[i])
        for (uint32_t j : graph.neighbours(static_cast<uint32_t>(i))) next[j] = 1;
    mask = std::move(next);
  }
  std::vector<uint32_t> list;
  for (std::size_t i = 0; i < mask.size(); ++i)
    if (mask[i]) list.push_back(static_cast<uint32_t>(i));
  return list;
}

// Refills each connected part of `region` harmonically in the gnomonic chart of its boundary.
// Parts whose boundary does not fit in an open hemisphere are left as they are.
void harmonicFill(const SurfelGraph& graph, const std::vector<uint32_t>& region, SpherePoints& x) {
  const std::size_t n = graph.vertexCount();
  std::vector<int32_t> label(n, -1);
  for (uint32_t i : region) label[i] = -2;
  std::vector<uint32_t> stack, part, boundary;
  std::vector<int32_t> slot(n, -1);  // index among the free vertices of the part being solved
  std::vector<Eigen::Vector2d> chart(n, Eigen::Vector2d::Zero());
  int32_t parts = 0;
  for (uint32_t seed : region) {
    if (label[seed] != -2) continue;
    part.clear();
    boundary.clear();
    stack.assign(1, seed);
    label[seed] = parts;
    while (!stack.empty()) {
      const uint32_t i = stack.back();
      stack.pop_back();
      part.push_back(i);
      for (uint32_t j : graph.neighbours(i)) {
        if (label[j] == -2) {
          label[j] = parts;
          stack.push_back(j);
        } else if (label[j] == -1) {
          label[j] = -3 - parts;  // boundary of this part
          boundary.push_back(j);
        }
      }
    }
    ++parts;
    if (boundary.size() < 3 || part.size() * 2 > n) {
      for (uint32_t j : boundary) label[j] = -1;
      continue;
    }
    std::sort(part.begin(), part.end());
    Vec3 centre = Vec3::Zero();
    for (uint32_t j : boundary) centre += x[j];
    bool fits = centre.norm() > 1e-9;
    if (fits) centre.normalize();
    for (uint32_t j : boundary) fits = fits && x[j].dot(centre) > 0.1;
    if (fits) {
      Vec3 c1, c2;
      tangentBasis(centre, c1, c2);
      // Free = the part, pinned = its boundary (which separates it from everything else).
      for (std::size_t k = 0; k < part.size(); ++k) slot[part[k]] = static_cast<int32_t>(k);
      for (uint32_t j : boundary) {
        const Vec3 y = x[j] / x[j].dot(centre);
        chart[j] = Eigen::Vector2d(y.dot(c1), y.dot(c2));
      }
      if (solveHarmonic<2>(graph, slot, part, chart, 1e-30))
        for (uint32_t i : part) x[i] = (centre + chart[i].x() * c1 + chart[i].y() * c2).normalized();
      for (uint32_t i : part) slot[i] = -1;
    }
    for (uint32_t j : boundary) label[j] = -1;
  }
}

// Moves reference t to its least-squares place against the points outside the region (which are
// held fixed): Gauss–Newton in the tangent plane with backtracking, from where it is.
void relocateReference(const ReferenceSet& refs, std::size_t t, double scale, const std::vector<uint8_t>& in_region,
                       SpherePoints& x) {
  const uint32_t r = refs.indices[t];
  const float* row = refs.row(t);
  const std::size_t n = x.size();
  auto energy = [&](const Vec3& xr, Vec3* grad, Eigen::Matrix3d* hess) {
    double e = 0.0;
    if (grad) {
      grad->setZero();
      hess->setZero();
    }
    for (std::size_t j = 0; j < n; ++j) {
      if (in_region[j]) continue;
      const double delta = row[j] / scale;
      if (!(delta > 0.0)) continue;
      const double c = xr.dot(x[j]), s = xr.cross(x[j]).norm();
      const double w = Objective::pairWeight(delta), res = arcFromSinCos(s, c) - delta;
      e += w * res * res;
      if (!grad || s < 1e-14) continue;
      const Vec3 tr = (x[j] - c * xr) / s;
      *grad -= 2.0 * w * res * tr;
      *hess += 2.0 * w * tr * tr.transpose();
    }
    return e;
  };
  Vec3 xr = x[r], g;
  Eigen::Matrix3d h;
  double e = energy(xr, &g, &h);
  for (int it = 0; it < 30; ++it) {
    Vec3 e1, e2;
    tangentBasis(xr, e1, e2);
    Eigen::Matrix<double, 3, 2> basis;
    basis << e1, e2;
    Eigen::Matrix2d h2 = basis.transpose() * h * basis;
    h2 += (1e-9 * h2.trace() + 1e-300) * Eigen::Matrix2d::Identity();
    Vec3 step = -(basis * h2.inverse() * basis.transpose() * g);
    if (step.norm() > kMaxStepRad) step *= kMaxStepRad / step.norm();
    bool accepted = false;
    for (int back = 0; back < 20 && !accepted; ++back, step *= 0.5) {
      const Vec3 trial = (xr + step).normalized();
      const double et = energy(trial, nullptr, nullptr);
      if (et < e) {
        xr = trial;
        accepted = true;
      }
    }
    if (!accepted) break;
    const double before = e;
    e = energy(xr, &g, &h);
    if (before - e <= 1e-12 * before) break;
  }
  x[r] = xr;
}

struct RepairOutcome {
  bool clean = false;
  std::size_t freed = 0;
};

// Untangles and relaxes the folded surfels of x with `rings` graph rings around them free.
RepairOutcome repairFolds(const LocalMaps& maps, Objective& objective, Minimizer& minimizer, SpherePoints& x,
                          int max_iterations, std::size_t max_free, double relax_stop) {
  const SurfelGraph& graph = *maps.graph;
  RepairOutcome outcome;
  for (int rings : {2, 4, 8, 16}) {
    std::vector<uint8_t> bad = badMask(maps, x, 0.0);
    if (std::none_of(bad.begin(), bad.end(), [](uint8_t b) { return b != 0; })) {
      outcome.clean = true;
      return outcome;
    }
    const std::vector<uint32_t> region = dilate(graph, bad, rings);
    if (region.size() > max_free) return outcome;
    outcome.freed = std::max(outcome.freed, region.size());
    harmonicFill(graph, region, x);
    // References inside the region are placed against the fixed rest first, then held: freeing
    // them with the region couples every region point to every reference, which Gauss–Newton
    // with per-point blocks resolves only slowly.
    std::vector<uint8_t> in_region(x.size(), 0);
    for (uint32_t i : region) in_region[i] = 1;
    std::vector<uint32_t> free;
    free.reserve(region.size());
    for (uint32_t i : region)
      if (objective.referenceOf(i) < 0) free.push_back(i);
    for (std::size_t t = 0; t < objective.referenceCount(); ++t)
      if (in_region[objective.referencePoint(t)]) relocateReference(objective.references(), t, objective.scale(), in_region, x);
    objective.setFree(free);
    objective.setPenalty(Penalty::kBarrier);
    // Untangle only if the refill (or the references' moves) left folds.
    if (!(objective.energy(x) < kInf)) {
      objective.setPenalty(Penalty::kUntangle);
      minimizer.run(objective, x, max_iterations, kStrictStop, [&] { return objective.minQ() > 0.0; });
      objective.setPenalty(Penalty::kBarrier);
    }
    if (objective.energy(x) < kInf) minimizer.run(objective, x, max_iterations, relax_stop, [] { return false; });
  }
  std::vector<uint8_t> bad = badMask(maps, x, 0.0);
  outcome.clean = std::none_of(bad.begin(), bad.end(), [](uint8_t b) { return b != 0; });
  return outcome;
}

// The scale that minimises the relative error Σ ((d − δ)/δ)², δ = g / ρ, of the reference rows
// for the map x as it is: ρ = Σ (d/g) / Σ (d/g)² (pairs with g = 0 left out); `fallback`
// without such pairs. Summed in order: the same bits whatever the thread count.
double fittedScale(const ReferenceSet& refs, const SpherePoints& x, double fallback) {
  const std::size_t n = x.size();
  double sum = 0.0, sum_squares = 0.0;
  for (std::size_t t = 0; t < refs.indices.size(); ++t) {
    const float* row = refs.row(t);
    const Vec3& xr = x[refs.indices[t]];
    for (std::size_t j = 0; j < n; ++j) {
      if (!(row[j] > 0.0f)) continue;
      const double ratio = arcFromSinCos(xr.cross(x[j]).norm(), xr.dot(x[j])) / double(row[j]);
      sum += ratio;
      sum_squares += ratio * ratio;
    }
  }
  return sum > 0.0 && sum_squares > 0.0 ? sum / sum_squares : fallback;
}

// S_D of eq. 2, for the report (the MDS stage's vectorised evaluation).
double referenceStress(const ReferenceSet& refs, const SpherePoints& x, double scale) {
  return refs.indices.empty() ? 0.0 : sphericalStress(refs, x, scale);
}

// ---- Large sets: solve on a Poisson-disk subset first ----

// Every reference, then surfels in a fixed pseudo-random order, each kept when no kept surfel lies
// within r; r is adjusted until about `target` are kept. Returns the kept indices, ascending, and r.
std::vector<uint32_t> coarseSubset(const SurfelSet& surfels, const ReferenceSet& refs, std::size_t target, double& r) {
  const std::size_t n = surfels.size();
  const PointKdTree tree(surfels.position);
  std::vector<uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  std::vector<uint64_t> key(n);
  for (std::size_t i = 0; i < n; ++i) key[i] = mix64(i ^ 0x636f61727365ull);
  std::sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return key[a] < key[b]; });
  r = medianSpacing(surfels) * std::sqrt(static_cast<double>(n) / static_cast<double>(target));
  std::vector<uint8_t> covered(n), kept(n);
  std::vector<std::pair<uint32_t, double>> hits;
  std::vector<uint32_t> chosen;
  for (int pass = 0; pass < 6; ++pass) {
    std::fill(covered.begin(), covered.end(), 0);
    std::fill(kept.begin(), kept.end(), 0);
    chosen.clear();
    auto take = [&](uint32_t i) {
      if (kept[i]) return;
      kept[i] = 1;
      chosen.push_back(i);
      tree.radius(surfels.position[i], r, hits);
      for (const auto& hit : hits) covered[hit.first] = 1;
    };
    for (uint32_t i : refs.indices) take(i);
    for (uint32_t i : order)
      if (!covered[i]) take(i);
    const double ratio = static_cast<double>(chosen.size()) / static_cast<double>(target);
    if (ratio > 0.85 && ratio < 1.2) break;
    r *= std::sqrt(ratio);
  }
  std::sort(chosen.begin(), chosen.end());
  return chosen;
}

// The subset's graph from the full one: two kept surfels are joined when their cells (the surfels
// nearest to each along the full graph, by one multi-source Dijkstra) touch. It keeps the full
// graph's topology, so thin parts are not bridged. Edge lengths are Euclidean.
SurfelGraph coarseGraph(const SurfelSet& surfels, const SurfelGraph& graph, const std::vector<uint32_t>& chosen,
                        std::vector<uint32_t>& cell) {
  const std::size_t n = graph.vertexCount(), m = chosen.size();
  std::vector<double> dist(n, kInf);
  cell.assign(n, UINT32_MAX);
  using Item = std::pair<double, uint32_t>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> queue;
  for (std::size_t k = 0; k < m; ++k) {
    dist[chosen[k]] = 0.0;
    cell[chosen[k]] = static_cast<uint32_t>(k);
    queue.emplace(0.0, chosen[k]);
  }
  while (!queue.empty()) {
    const auto [d, u] = queue.top();
    queue.pop();
    if (d != dist[u]) continue;
    for (uint32_t e = graph.offsets[u]; e < graph.offsets[u + 1]; ++e) {
      const uint32_t v = graph.targets[e];
      const double nd = d + graph.weights[e];
      // Ties go to the lower cell, so the labels do not depend on the queue's order.
      if (nd < dist[v] || (nd == dist[v] && cell[u] < cell[v])) {
        const bool improved = nd < dist[v];
        dist[v] = nd;
        cell[v] = cell[u];
        if (improved) queue.emplace(nd, v);
      }
    }
  }
  std::vector<std::vector<uint32_t>> adjacent(m);
  for (std::size_t u = 0; u < n; ++u)
    for (uint32_t e = graph.offsets[u]; e < graph.offsets[u + 1]; ++e) {
      const uint32_t a = cell[u], b = cell[graph.targets[e]];
      if (a != b && a != UINT32_MAX && b != UINT32_MAX) adjacent[a].push_back(b);
    }
  SurfelGraph coarse;
  coarse.offsets.assign(m + 1, 0);
  for (std::size_t k = 0; k < m; ++k) {
    std::sort(adjacent[k].begin(), adjacent[k].end());
    adjacent[k].erase(std::unique(adjacent[k].begin(), adjacent[k].end()), adjacent[k].end());
    coarse.offsets[k + 1] = coarse.offsets[k] + static_cast<uint32_t>(adjacent[k].size());
    for (uint32_t b : adjacent[k]) {
      coarse.targets.push_back(b);
      coarse.weights.push_back((surfels.position[chosen[k]] - surfels.position[chosen[b]]).norm());
    }
  }
  return coarse;
}

}  // namespace

Result<SpherePoints> foldFreeMap(const SurfelSet& surfels, const SurfelGraph& graph, const ReferenceSet& refs,
                                 double scale, SpherePoints sphere, const FoldFreeOptions& options,
                                 FoldFreeReport* report) {
  const auto start = std::chrono::steady_clock::now();
  const std::size_t n = graph.vertexCount();
  if (n < 4 || surfels.size() != n || !surfels.hasNormals())
    return Status(ErrorCode::kInvalidArgument,
                  "fold-free map: needs at least 4 surfels with normals, matching the graph (surfels: " +
                      std::to_string(surfels.size()) + ", graph: " + std::to_string(n) + ")");
  if (!refs.indices.empty() && refs.surfelCount() != n)
    return Status(ErrorCode::kInvalidArgument, "fold-free map: the reference rows do not match the graph");
  if (!(scale > 0.0) || !std::isfinite(scale))
    return Status(ErrorCode::kInvalidArgument, "fold-free map: the distance scale must be positive and finite");
  if (!sphere.empty() && sphere.size() != n)
    return Status(ErrorCode::kInvalidArgument, "fold-free map: the sphere has " + std::to_string(sphere.size()) +
                                                   " points for " + std::to_string(n) + " surfels");
  for (const Vec3& p : sphere)
    if (!p.allFinite() || !(p.norm() > 0.0))
      return Status(ErrorCode::kInvalidArgument, "fold-free map: the sphere has a non-finite or zero point");
  std::size_t components = 0;
  componentLabels(graph, &components);
  if (components != 1)
    return Status(ErrorCode::kDisconnected, "fold-free map: the surfel graph falls apart into " +
                                                std::to_string(components) + " pieces (bridge it first)");
  FoldFreeReport local_report;
  FoldFreeReport& rep = report ? *report : local_report;
  rep = FoldFreeReport{};
  const LocalMaps maps = buildLocalMaps(surfels, graph);
  Objective objective(maps, refs, scale, options.barrier_weight);
  Minimizer minimizer;
  auto log = [&](const char* step, const SpherePoints& x) {
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    rep.stress.push_back({step, referenceStress(refs, x, objective.scale()), ms, minimizer.total_steps});
  };
  minimizer.graph = &graph;
  auto announce = [&](const std::string& step, std::size_t count, double fraction) {
    if (options.progress) options.progress(step + " " + std::to_string(count) + " surfels", fraction);
  };
  const int iterations = std::max(options.max_iterations, 1);
  const int repair_iterations = std::min(iterations, 200);
  const std::size_t max_local = n / 3;  // larger folded regions are global: rebuilt, not repaired
  std::vector<uint32_t> all(n);
  std::iota(all.begin(), all.end(), 0u);

  // Step 2 on every point (when x has no folded or degenerate surfel), then the scale and the map
  // minimise the relative stress jointly: the scale is refitted to the relaxed map (closed form)
  // and the map relaxed again, while the scale moves by more than kScaleRefitTolerance.
  auto relaxAndRefit = [&](SpherePoints& x, const std::string& prefix, double progress) {
    objective.setFree(all);
    objective.setPenalty(Penalty::kBarrier);
    objective.energy(x);
    if (!(objective.minQ() > 0.0)) return;
    announce("relaxing", n, progress);
    minimizer.run(objective, x, iterations, options.relax_stop, [] { return false; });
    log((prefix + "relaxed").c_str(), x);
    for (int round = 0; options.refit_scale && round < kScaleRefits; ++round) {
      const double refit = fittedScale(refs, x, objective.scale());
      if (!(std::abs(refit / objective.scale() - 1.0) > kScaleRefitTolerance)) break;
      objective.setScale(refit);
      minimizer.run(objective, x, iterations, options.relax_stop, [] { return false; });
      log((prefix + "rescaled-relaxed").c_str(), x);
    }
  };

  // Large sets: 1 and 2 on a subset of about kCoarseTarget surfels (the stage that needs a few
  // hundred Newton steps), every other surfel harmonic between them, then 3 and a short 2.
  auto buildMultilevel = [&](bool first, std::size_t target) -> Result<SpherePoints> {
    double radius = 0.0;
    const std::vector<uint32_t> chosen = coarseSubset(surfels, refs, target, radius);
    SurfelSet coarse;
    for (uint32_t i : chosen) {
      coarse.position.push_back(surfels.position[i]);
      coarse.normal.push_back(surfels.normal[i]);
    }
    std::vector<uint32_t> cell;
    const SurfelGraph coarse_graph = coarseGraph(surfels, graph, chosen, cell);
    std::vector<int32_t> coarse_of(n, -1);
    for (std::size_t k = 0; k < chosen.size(); ++k) coarse_of[chosen[k]] = static_cast<int32_t>(k);
    ReferenceSet coarse_refs;
    coarse_refs.distances.resize(refs.indices.size() * chosen.size());
    for (std::size_t t = 0; t < refs.indices.size(); ++t) {
      coarse_refs.indices.push_back(static_cast<uint32_t>(coarse_of[refs.indices[t]]));
      for (std::size_t k = 0; k < chosen.size(); ++k) coarse_refs.distances[t * chosen.size() + k] = refs.row(t)[chosen[k]];
    }
    FoldFreeReport coarse_report;
    FoldFreeOptions coarse_options = options;
    coarse_options.relax_stop = std::min(options.relax_stop, kStrictStop);
    coarse_options.progress = nullptr;
    announce("relaxing a subset of", chosen.size(), 0.0);
    Result<SpherePoints> coarse_map =
        foldFreeMap(coarse, coarse_graph, coarse_refs, scale, {}, coarse_options, &coarse_report);
    if (!coarse_map.ok()) return coarse_map.status();
    if (coarse_report.folded_after > 0.0)
      return Status(ErrorCode::kInvalidArgument, "fold-free map: the map of a subset of " + std::to_string(chosen.size()) +
                                                     " surfels stays folded");
    if (coarse_report.scale != objective.scale()) objective.setScale(coarse_report.scale);  // refitted on the subset
    const double coarse_start =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count() - coarse_report.ms;
    for (const StressStep& step : coarse_report.stress)
      rep.stress.push_back({(first ? "coarse-" : "rebuilt-coarse-") + step.step, step.stress, coarse_start + step.ms,
                            minimizer.total_steps + step.newton_steps});
    minimizer.total_steps += coarse_report.stress.empty() ? 0 : coarse_report.stress.back().newton_steps;
    // Prolongation: every other surfel placed by the first-order (least-squares local) maps of
    // the kept surfels of its own and its neighbours' cells, blended by inverse squared distance.
    // (Harmonic interpolation between the kept surfels folds where the map is anisotropic.)
    const LocalMaps coarse_maps = buildLocalMaps(coarse, coarse_graph);
    std::vector<Vec3> jac1(chosen.size()), jac2(chosen.size()), basis1(chosen.size()), basis2(chosen.size());
    for (std::size_t k = 0; k < chosen.size(); ++k) {
      localJacobian(coarse_maps, *coarse_map, k, jac1[k], jac2[k]);
      tangentBasis(coarse.normal[k], basis1[k], basis2[k]);
    }
    SpherePoints x(n);
    const double soft = 0.01 * radius * radius;
#pragma omp parallel for schedule(static) if (n >= kParallelMin)
    for (std::size_t i = 0; i < n; ++i) {
      if (coarse_of[i] >= 0) {
        x[i] = (*coarse_map)[coarse_of[i]];
        continue;
      }
      uint32_t cells[64];
      std::size_t count = 0;
      cells[count++] = cell[i];
      for (uint32_t j : graph.neighbours(static_cast<uint32_t>(i)))
        if (count < 64 && std::find(cells, cells + count, cell[j]) == cells + count) cells[count++] = cell[j];
      Vec3 sum = Vec3::Zero();
      for (std::size_t c = 0; c < count; ++c) {
        const uint32_t k = cells[c];
        const Vec3 d = surfels.position[i] - coarse.position[k];
        const Vec3 guess = (*coarse_map)[k] + d.dot(basis1[k]) * jac1[k] + d.dot(basis2[k]) * jac2[k];
        sum += guess.normalized() / (d.squaredNorm() + soft);
      }
      x[i] = sum.normalized();
    }
    const auto [positive, negative] = orientationCounts(maps, x);
    if (negative > positive) mirror(x);
    if (first) rep.folded_before = foldedFraction(surfels, graph, x);
    log(first ? "prolonged" : "rebuilt-prolonged", x);
    // The first-order extension is only approximately one-to-one where the map is anisotropic:
    // untangle before the local repair.
    // The folds are scattered and small: untangle them by the penalty alone (O(E) a step, short
    // CG solves), kUntangleRings rings around each free. Every kUntangleRound steps the free set
    // shrinks to the rings around the folds left: most folds go in the first steps, and the last
    // few would otherwise cost a step over all of them.
    {
      auto nearFolds = [&] { return dilate(graph, badMask(maps, x, 0.0), kUntangleRings); };
      std::vector<uint32_t> near_folds = nearFolds();
      if (!near_folds.empty()) {
        announce("untangling", near_folds.size(), 0.65);
        objective.setPenalty(Penalty::kUntangle);
        objective.setStress(false);
        minimizer.cg_iterations = 10;
        for (int budget = repair_iterations; budget > 0 && !near_folds.empty();) {
          objective.setFree(near_folds);
          const MinimizeResult round = minimizer.run(objective, x, std::min(budget, kUntangleRound), kStrictStop,
                                                     [&] { return objective.minQ() > 0.0; });
          if (round.iterations == 0 || objective.minQ() > 0.0) break;
          budget -= round.iterations;
          near_folds = nearFolds();
        }
        minimizer.cg_iterations = 50;
        objective.setStress(true);
        log(first ? "untangled" : "rebuilt-untangled", x);
      }
    }
    const RepairOutcome outcome = repairFolds(maps, objective, minimizer, x, repair_iterations, max_local, options.relax_stop);
    if (outcome.freed > 0) log(first ? "repaired" : "rebuilt-repaired", x);
    objective.setFree(all);
    objective.setPenalty(Penalty::kBarrier);
    if (objective.energy(x) < kInf) {
      announce("relaxing", n, 0.85);
      minimizer.cg_iterations = 10;
      minimizer.run(objective, x, std::min(iterations, kFineIterations), options.relax_stop, [] { return false; });
      minimizer.cg_iterations = 50;
      log(first ? "relaxed" : "rebuilt-relaxed", x);
    }
    return x;
  };

  // Steps 1 and 2 (and 3 for the few folds the harmonic start may have).
  auto build = [&](bool first) -> Result<SpherePoints> {
    if (n >= kMultilevelMin) {
      // The subset's graph can join thin parts that the full graph keeps apart; then its map
      // folds, and the full set is solved directly.
      const std::size_t logged = rep.stress.size();
      // One subset of kCoarseTarget under a very large set is dearer than two levels: the armadillo
      // at 1.28M took 23 s to its prolongation from 5,000 surfels, and 10 s through 40,000 (whose
      // own map is multilevel), to a lower eq. 3.
      const std::size_t target = n >= kMaxCoarsening * kMultilevelMin ? n / kMaxCoarsening : kCoarseTarget;
      Result<SpherePoints> x = buildMultilevel(first, target);
      // A denser subset where the coarse map folds (a thin part its graph cannot resolve), on
      // sets too large for the direct fallback.
      if (!x.ok() && n > kDirectHarmonicMax) x = buildMultilevel(first, 4 * target);
      if (x.ok() && (foldedFraction(surfels, graph, *x) == 0.0 || n > kDirectHarmonicMax)) return x;
      if (n > kDirectHarmonicMax) return x.status();
      rep.stress.resize(logged);
    }
    HarmonicStart harmonic(surfels, graph, refs);
    SpherePoints x = harmonic.solve();
    if (x.empty()) return Status(ErrorCode::kInvalidArgument, "fold-free map: the harmonic start could not be solved");
    const auto [positive, negative] = orientationCounts(maps, x);
    if (negative > positive) mirror(x);
    if (first) rep.folded_before = foldedFraction(surfels, graph, x);
    log(first ? "harmonic" : "rebuilt-harmonic", x);
    centreByMobius(maps, x);
    log(first ? "centred" : "rebuilt-centred", x);
    const RepairOutcome outcome = repairFolds(maps, objective, minimizer, x, repair_iterations, max_local, options.relax_stop);
    if (outcome.freed > 0) log(first ? "repaired" : "rebuilt-repaired", x);
    relaxAndRefit(x, first ? "" : "rebuilt-", 0.1);
    return x;
  };

  if (sphere.empty()) {
    Result<SpherePoints> built = build(true);
    if (!built.ok()) return built.status();
    sphere = std::move(*built);
  } else {
    for (Vec3& p : sphere)
      if (std::abs(p.norm() - 1.0) > 1e-14) p.normalize();
    rep.folded_before = foldedFraction(surfels, graph, sphere);
    log("input", sphere);
    // Work with the orientation of the majority; hand the map back in the caller's.
    const auto [positive, negative] = orientationCounts(maps, sphere);
    const bool flipped = negative > positive;
    if (flipped) mirror(sphere);
    if (rep.folded_before > 0.0)
      announce("repairing the folds of", static_cast<std::size_t>(std::llround(rep.folded_before * double(n))), 0.0);
    const RepairOutcome outcome = repairFolds(maps, objective, minimizer, sphere, repair_iterations, max_local, options.relax_stop);
    if (outcome.freed > 0) log("repaired", sphere);
    if (!outcome.clean) {
      Result<SpherePoints> built = build(false);
      if (!built.ok()) return built.status();
      sphere = std::move(*built);
    } else {
      if (options.refit_scale) relaxAndRefit(sphere, "", 0.5);
      if (flipped) mirror(sphere);
    }
  }
  rep.folded_after = foldedFraction(surfels, graph, sphere);
  rep.scale = objective.scale();
  rep.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  return sphere;
}

}  // namespace surfelwave
