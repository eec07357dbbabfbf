// Dense spherical MDS (Darom, Ruggeri, Saupe, Kiryati 2006, §3.2; after Cox & Cox 1991, Elad &
// Kimmel 2002 and Bankirer & Kiryati 2003), with the details of ALGORITHMS.md §3.3 and §4:
//   1. the n references alone (the n × n block of their rows) by Riemannian Polak–Ribière+ CG
//      with Armijo backtracking along the normalising retraction, from one classical-scaling
//      start (top three eigenvectors of cos δ, rows normalised) and random ones, best kept;
//      the scale ρ (δ = g / ρ) is chosen here (§4.3 A, B or D);
//   2. every other surfel started at the normalised constant-nodal Franke–Nielson mean of the
//      reference images (§3.3);
//   3. every non-reference surfel moved alone against the fixed references (the problem is
//      separable, §0.3) by Levenberg–Marquardt in its tangent plane, in parallel;
//   4. all points relaxed together by the same CG (optional: it lowers S_D but, as measured in
//      §4.3b, may raise the mapping error of eq. 3, which is dominated by short distances);
//   5. a random rotation and a fresh CG start, kept only when it lowers S_D.
// Departures from the paper: points are unit vectors, not angles, so the pole problem that the
// paper's step 5 works around does not arise (§0.2); step 5 is kept as a cheap restart. Step 3
// is LM per point instead of a global CG. Steps 4 and 5 are capped at
// `relax_iterations` CG iterations each (every iteration is one or two O(n·N) passes).
// The baseline of Table 4 (constrained spherical MDS of 1000–5000 references, then
// interpolation) maps every other surfel by the §3.3 weighting alone — pure interpolation, no
// per-surfel least squares — so that it shows what interpolation recovers.
//
// Scale D's coverage check: the fraction of 2000 evenly spread (Fibonacci) directions that lie
// within twice the mean nearest-reference arc of some reference; a map passes at 0.99.
//
// Determinism: every sum over surfels is split into fixed blocks (their size depends only on N)
// and combined in block order, so the result is identical for any number of threads. The hot
// loops use short vectors (GCC/Clang vector extensions): two lanes on any target, four in
// kernels compiled for AVX2 + FMA and chosen at run time; the two may differ in the last bits.
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <numeric>
#include <Eigen/Eigenvalues>
#include <Eigen/QR>

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__)) && !defined(SURFELWAVE_NO_AVX2)
#include <immintrin.h>
#define SURFELWAVE_AVX2 1
#else
#define SURFELWAVE_AVX2 0
#endif

#include "util/sphere_math.h"
#include "surfelwave/mapping.h"
#include "util/random.h"

// The four-lane helpers below are always inlined into AVX2 code; the ABI note about passing
// 32-byte vectors without AVX does not apply to them.
#if defined(__clang__)
#pragma clang diagnostic ignored "-Wpsabi"
#elif defined(__GNUC__)
#pragma GCC diagnostic ignored "-Wpsabi"
#endif

namespace surfelwave {
namespace {

// ---------------------------------------------------------------------------------------------
// Short vectors of doubles (GCC/Clang vector extensions): two lanes on any target, four in the
// kernels compiled for AVX2 + FMA, which are chosen at run time when the CPU has them. Vectors
// are passed by reference so that no ABI of 32-byte arguments is involved.

typedef double V2 __attribute__((vector_size(16)));
typedef int64_t M2 __attribute__((vector_size(16)));
typedef float F2 __attribute__((vector_size(8)));
typedef double V4 __attribute__((vector_size(32)));
typedef int64_t M4 __attribute__((vector_size(32)));
typedef float F4 __attribute__((vector_size(16)));

template <class V>
struct LaneTypes;
template <>
struct LaneTypes<V2> {
  using Mask = M2;
  using Floats = F2;
  static constexpr std::size_t kWidth = 2;
};
template <>
struct LaneTypes<V4> {
  using Mask = M4;
  using Floats = F4;
  static constexpr std::size_t kWidth = 4;
};
template <class V>
using MaskOf = typename LaneTypes<V>::Mask;
template <class V>
constexpr std::size_t kWidthOf = LaneTypes<V>::kWidth;

constexpr std::size_t kPad = 4;
constexpr std::size_t kParallelPairs = std::size_t(1) << 21;  // reference–point pairs worth threads    // point and reference arrays are padded to the widest vector
constexpr double kMinSine = 1e-9;  // pairs with |x_i × x_j| below this give no gradient (§4.1)

template <class V>
[[gnu::always_inline]] inline V splat(double a) {
  V v;
  for (std::size_t i = 0; i < kWidthOf<V>; ++i) v[i] = a;
  return v;
}
template <class V>
[[gnu::always_inline]] inline V loadLanes(const double* p) {
  V v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
template <class V>
[[gnu::always_inline]] inline void storeLanes(double* p, const V& v) {
  std::memcpy(p, &v, sizeof v);
}
template <class V>
[[gnu::always_inline]] inline V loadFloatLanes(const float* p) {
  typename LaneTypes<V>::Floats f;
  std::memcpy(&f, p, sizeof f);
  return __builtin_convertvector(f, V);
}
template <class V>
[[gnu::always_inline]] inline V select(const MaskOf<V>& m, const V& a, const V& b) {
  using M = MaskOf<V>;
  return (V)(((M)a & m) | ((M)b & ~m));
}
template <class V>
[[gnu::always_inline]] inline MaskOf<V> less(const V& a, const V& b) {
  return (MaskOf<V>)(a < b);
}
template <class V>
[[gnu::always_inline]] inline double sumLanes(const V& v) {
  if constexpr (kWidthOf<V> == 2) {
    return v[0] + v[1];
  } else {
    return (v[0] + v[1]) + (v[2] + v[3]);
  }
}
template <class V>
[[gnu::always_inline]] inline V sqrtLanes(const V& v) {
  if constexpr (kWidthOf<V> == 2) {
#if defined(__SSE2__)
    return (V)_mm_sqrt_pd((__m128d)v);
#else
    return V{std::sqrt(v[0]), std::sqrt(v[1])};
#endif
  } else {  // two halves: SSE2 is available to every x86-64 target
    const V2 lo = sqrtLanes<V2>(V2(__builtin_shufflevector(v, v, 0, 1)));
    const V2 hi = sqrtLanes<V2>(V2(__builtin_shufflevector(v, v, 2, 3)));
    return __builtin_shufflevector(lo, hi, 0, 1, 2, 3);
  }
}

// atan2(s, c) for s ≥ 0, in [0, π], to about 1e-16, branch-free. With q = min(s, |c|) /
// max(s, |c|) in [0, 1]: atan q = atan u for q ≤ tan(π/8), else π/4 + atan u with
// u = (q − 1)/(q + 1), so |u| ≤ tan(π/8) and atan u = u P(u²), P the degree-10 Chebyshev fit of
// atan(√z)/√z on [0, tan²(π/8)] (mpmath chebyfit; error 3.5e-17, below double rounding),
// evaluated by Estrin's scheme for a short dependency chain. The octant is then restored from
// s > |c| and c < 0. With kInverseSine, `inv_s` receives 1/s where s ≥ kMinSine and 0 elsewhere,
// sharing the division with the reduction (1/s = den/(s·den), 1/den = s/(s·den)).
template <bool kInverseSine, class V>
[[gnu::always_inline]] inline V arcLanes(const V& s, const V& c, V* inv_s) {
  using M = MaskOf<V>;
  const M negative = less(c, splat<V>(0.0));
  const V ac = select<V>(negative, -c, c);
  const M sine_larger = less(ac, s);
  const V big = select<V>(sine_larger, s, ac), small = select<V>(sine_larger, ac, s);
  const M upper = less(splat<V>(0.41421356237309503) * big, small);
  const V num = select<V>(upper, small - big, small);
  V den = select<V>(upper, small + big, big);
  den = select<V>(less(splat<V>(0.0), den), den, splat<V>(1.0));  // s = c = 0 (padding): u = 0
  V u;
  if constexpr (kInverseSine) {
    const M ok = (M)(s >= splat<V>(kMinSine));
    const V safe_s = select<V>(ok, s, splat<V>(1.0));
    const V inv = splat<V>(1.0) / (safe_s * den);
    u = num * (safe_s * inv);
    *inv_s = select<V>(ok, den * inv, splat<V>(0.0));
  } else {
    u = num / den;
  }
  const V z = u * u, z2 = z * z, z4 = z2 * z2, z8 = z4 * z4;
  const V p01 = splat<V>(-0.3333333333332844) * z + splat<V>(1.0);
  const V p23 = splat<V>(-0.14285714180976467) * z + splat<V>(0.1999999999885511);
  const V p45 = splat<V>(-0.09090773074808414) * z + splat<V>(0.11111106180455946);
  const V p67 = splat<V>(-0.06640233930429408) * z + splat<V>(0.07689953496306857);
  const V p89 = splat<V>(-0.04348052215716462) * z + splat<V>(0.056883492268090106);
  const V q0 = p23 * z2 + p01, q1 = p67 * z2 + p45, q2 = splat<V>(0.021135373157693246) * z2 + p89;
  const V p = (q1 * z4 + q0) + q2 * z8;
  V t = select<V>(upper, splat<V>(M_PI_4), splat<V>(0.0)) + u * p;
  t = select<V>(sine_larger, splat<V>(M_PI_2) - t, t);
  return select<V>(negative, splat<V>(M_PI) - t, t);
}

#if SURFELWAVE_AVX2
bool haveAvx2() {
  static const bool yes = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return yes;
}
#endif

// ---------------------------------------------------------------------------------------------
// Points as structure of arrays: x, y, z each padded with zero vectors to a multiple of kPad.
// A zero padding point contributes nothing (its sine is 0 and its δ is set to 0).

struct Soa {
  std::size_t size = 0, padded = 0;
  std::vector<double> data;  // 3 × padded

  void resize(std::size_t n) {
    size = n;
    padded = (n + kPad - 1) / kPad * kPad;
    data.assign(3 * padded, 0.0);
  }
  double* x() { return data.data(); }
  double* y() { return data.data() + padded; }
  double* z() { return data.data() + 2 * padded; }
  const double* x() const { return data.data(); }
  const double* y() const { return data.data() + padded; }
  const double* z() const { return data.data() + 2 * padded; }
  Eigen::Vector3d get(std::size_t i) const { return {x()[i], y()[i], z()[i]}; }
  void set(std::size_t i, const Eigen::Vector3d& v) {
    x()[i] = v.x();
    y()[i] = v.y();
    z()[i] = v.z();
  }
};

Soa toSoa(const SpherePoints& points) {
  Soa soa;
  soa.resize(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) soa.set(i, points[i]);
  return soa;
}
SpherePoints fromSoa(const Soa& soa) {
  SpherePoints points(soa.size);
  for (std::size_t i = 0; i < soa.size; ++i) points[i] = soa.get(i);
  return points;
}

// ---------------------------------------------------------------------------------------------
// S_D and its Riemannian gradient (ALGORITHMS.md §4.1).

// The functional: references `refs` (n indices into the N points) with rows of geodesics
// (row t of length ≥ N at rows + t·stride), δ = g · inv_scale, normalised by inv_z = 1 / Σ δ².
struct StressProblem {
  const float* rows = nullptr;
  std::size_t stride = 0;
  const uint32_t* refs = nullptr;
  std::size_t n = 0;
  std::size_t count = 0;  // N
  double inv_scale = 1.0;
  double inv_z = 1.0;
  bool parallel = true;   // false inside an outer parallel loop
};

// Block size over points: a multiple of kPad, at least 256, at most 256 blocks; a function of N.
std::size_t blockSize(std::size_t count) {
  const std::size_t per = (count + 255) / 256;
  return std::max<std::size_t>(256, (per + kPad - 1) / kPad * kPad);
}

struct StressWorkspace {
  std::vector<double> rx, ry, rz;     // reference positions
  std::vector<double> block_num;      // per block
  std::vector<double> block_ref;      // per block × n × 4: Σ w x, Σ w y, Σ w z, Σ w c
};

template <bool kGradient, class V>
[[gnu::always_inline]] inline void pairLanes(const V& X, const V& Y, const V& Z, const V& xj, const V& yj, const V& zj,
                                             const V& delta, V& num, V& sx, V& sy, V& sz, V& sc, V& gx, V& gy, V& gz) {
  const V c = X * xj + Y * yj + Z * zj;
  const V cx = Y * zj - Z * yj, cy = Z * xj - X * zj, cz = X * yj - Y * xj;
  const V s = sqrtLanes(cx * cx + cy * cy + cz * cz);
  V inv_s;
  const V r = arcLanes<kGradient>(s, c, &inv_s) - delta;
  num += r * r;
  if constexpr (kGradient) {
    // w (x_t − c x_j) = (d − δ)(−t_tj): the pair's gradient at x_j; w (x_j − c x_t) at x_t.
    const V w = -r * inv_s;
    gx += w * (X - c * xj);
    gy += w * (Y - c * yj);
    gz += w * (Z - c * zj);
    sx += w * xj;
    sy += w * yj;
    sz += w * zj;
    sc += w * c;
  }
}

// One block of `count` points against all n references; returns Σ (d − δ)². With kGradient,
// adds the points' gradient terms into g and writes the references' partial sums. The arrays
// are padded to kPad with zero points, which contribute nothing (their δ is set to 0).
template <bool kGradient, class V>
[[gnu::always_inline]] inline double blockKernel(const double* rx, const double* ry, const double* rz, std::size_t n,
                                                 const float* rows, std::size_t stride, double inv_scale,
                                                 const double* x, const double* y, const double* z,
                                                 std::size_t count, double* gx, double* gy, double* gz,
                                                 double* ref_partial) {
  constexpr std::size_t kW = kWidthOf<V>;
  double num = 0.0;
  const V inv = splat<V>(inv_scale);
  for (std::size_t t = 0; t < n; ++t) {
    const V X = splat<V>(rx[t]), Y = splat<V>(ry[t]), Z = splat<V>(rz[t]);
    const float* row = rows + t * stride;
    V nm = splat<V>(0.0), sx = nm, sy = nm, sz = nm, sc = nm;
    for (std::size_t j = 0; j < count; j += kW) {
      V delta;
      if (j + kW <= count) {
        delta = loadFloatLanes<V>(row + j) * inv;
      } else {  // the last points of the last block: the other lanes are zero padding points
        for (std::size_t l = 0; l < kW; ++l) delta[l] = j + l < count ? double(row[j + l]) * inv_scale : 0.0;
      }
      V g0 = splat<V>(0.0), g1 = g0, g2 = g0;
      if constexpr (kGradient) {
        g0 = loadLanes<V>(gx + j);
        g1 = loadLanes<V>(gy + j);
        g2 = loadLanes<V>(gz + j);
      }
      pairLanes<kGradient, V>(X, Y, Z, loadLanes<V>(x + j), loadLanes<V>(y + j), loadLanes<V>(z + j), delta, nm, sx, sy,
                              sz, sc, g0, g1, g2);
      if constexpr (kGradient) {
        storeLanes<V>(gx + j, g0);
        storeLanes<V>(gy + j, g1);
        storeLanes<V>(gz + j, g2);
      }
    }
    num += sumLanes(nm);
    if constexpr (kGradient) {
      ref_partial[4 * t + 0] = sumLanes(sx);
      ref_partial[4 * t + 1] = sumLanes(sy);
      ref_partial[4 * t + 2] = sumLanes(sz);
      ref_partial[4 * t + 3] = sumLanes(sc);
    }
  }
  return num;
}

#define SURFELWAVE_BLOCK_PARAMS                                                                                 \
  const double *rx, const double *ry, const double *rz, std::size_t n, const float *rows, std::size_t stride, \
      double inv_scale, const double *x, const double *y, const double *z, std::size_t count, double *gx,      \
      double *gy, double *gz, double *ref_partial
#define SURFELWAVE_BLOCK_ARGS rx, ry, rz, n, rows, stride, inv_scale, x, y, z, count, gx, gy, gz, ref_partial

double blockStress2(SURFELWAVE_BLOCK_PARAMS) { return blockKernel<false, V2>(SURFELWAVE_BLOCK_ARGS); }
double blockGradient2(SURFELWAVE_BLOCK_PARAMS) { return blockKernel<true, V2>(SURFELWAVE_BLOCK_ARGS); }
#if SURFELWAVE_AVX2
__attribute__((target("avx2,fma"))) double blockStress4(SURFELWAVE_BLOCK_PARAMS) {
  return blockKernel<false, V4>(SURFELWAVE_BLOCK_ARGS);
}
__attribute__((target("avx2,fma"))) double blockGradient4(SURFELWAVE_BLOCK_PARAMS) {
  return blockKernel<true, V4>(SURFELWAVE_BLOCK_ARGS);
}
#endif

// Σ (d − δ)² of one block (gx, gy, gz, ref_partial unused, may be null), or, with `gradient`,
// that and the block's gradient terms.
double blockPass(bool gradient, SURFELWAVE_BLOCK_PARAMS) {
#if SURFELWAVE_AVX2
  if (haveAvx2()) return gradient ? blockGradient4(SURFELWAVE_BLOCK_ARGS) : blockStress4(SURFELWAVE_BLOCK_ARGS);
#endif
  return gradient ? blockGradient2(SURFELWAVE_BLOCK_ARGS) : blockStress2(SURFELWAVE_BLOCK_ARGS);
}

// S_D at `points`; with `gradient`, also its Riemannian gradient (tangent at every point).
double evaluateStress(const StressProblem& problem, const Soa& points, Soa* gradient, StressWorkspace& ws) {
  const std::size_t n = problem.n, count = problem.count;
  ws.rx.resize(n);
  ws.ry.resize(n);
  ws.rz.resize(n);
  for (std::size_t t = 0; t < n; ++t) {
    const uint32_t i = problem.refs[t];
    ws.rx[t] = points.x()[i];
    ws.ry[t] = points.y()[i];
    ws.rz[t] = points.z()[i];
  }
  const std::size_t size = blockSize(count);
  const std::size_t blocks = (count + size - 1) / size;
  ws.block_num.resize(blocks);
  if (gradient) {
    ws.block_ref.resize(blocks * n * 4);
    if (gradient->size != count) gradient->resize(count);
  }
  // Threads only where the work pays for waking them (a busy machine makes every parallel
  // region cost up to a scheduler time slice).
  const bool parallel = problem.parallel && blocks > 1 && n * count >= kParallelPairs;
#pragma omp parallel for schedule(static) if (parallel)
  for (std::size_t b = 0; b < blocks; ++b) {
    const std::size_t j0 = b * size, m = std::min(size, count - j0);
    if (gradient) {
      const std::size_t end = std::min(j0 + size, gradient->padded);
      std::fill(gradient->x() + j0, gradient->x() + end, 0.0);
      std::fill(gradient->y() + j0, gradient->y() + end, 0.0);
      std::fill(gradient->z() + j0, gradient->z() + end, 0.0);
      ws.block_num[b] = blockPass(true, ws.rx.data(), ws.ry.data(), ws.rz.data(), n, problem.rows + j0, problem.stride,
                                  problem.inv_scale, points.x() + j0, points.y() + j0, points.z() + j0, m,
                                  gradient->x() + j0, gradient->y() + j0, gradient->z() + j0,
                                  ws.block_ref.data() + b * n * 4);
    } else {
      ws.block_num[b] = blockPass(false, ws.rx.data(), ws.ry.data(), ws.rz.data(), n, problem.rows + j0, problem.stride,
                                  problem.inv_scale, points.x() + j0, points.y() + j0, points.z() + j0, m, nullptr,
                                  nullptr, nullptr, nullptr);
    }
  }
  double num = 0.0;
  for (std::size_t b = 0; b < blocks; ++b) num += ws.block_num[b];
  if (gradient) {
    for (std::size_t t = 0; t < n; ++t) {
      double s[4] = {0.0, 0.0, 0.0, 0.0};
      for (std::size_t b = 0; b < blocks; ++b)
        for (int k = 0; k < 4; ++k) s[k] += ws.block_ref[(b * n + t) * 4 + k];
      const uint32_t i = problem.refs[t];
      gradient->x()[i] += s[0] - ws.rx[t] * s[3];
      gradient->y()[i] += s[1] - ws.ry[t] * s[3];
      gradient->z()[i] += s[2] - ws.rz[t] * s[3];
    }
    const double factor = 2.0 * problem.inv_z;
    double* gx = gradient->x();
    double* gy = gradient->y();
    double* gz = gradient->z();
    const double* px = points.x();
    const double* py = points.y();
    const double* pz = points.z();
    for (std::size_t i = 0; i < count; ++i) {
      // Scale, and remove the rounding-level normal component left by the reference sums.
      const double a = gx[i] * factor, b = gy[i] * factor, c = gz[i] * factor;
      const double normal = a * px[i] + b * py[i] + c * pz[i];
      gx[i] = a - normal * px[i];
      gy[i] = b - normal * py[i];
      gz[i] = c - normal * pz[i];
    }
  }
  return num * problem.inv_z;
}

// Σ g² over the rows' first `count` columns, in fixed row order.
double sumOfSquares(const float* rows, std::size_t stride, std::size_t n, std::size_t count) {
  std::vector<double> per_row(n, 0.0);
#pragma omp parallel for schedule(static) if (n * count >= kParallelPairs)
  for (std::size_t t = 0; t < n; ++t) {
    const float* row = rows + t * stride;
    double s0 = 0.0, s1 = 0.0;
    std::size_t j = 0;
    for (; j + 2 <= count; j += 2) {
      s0 += double(row[j]) * double(row[j]);
      s1 += double(row[j + 1]) * double(row[j + 1]);
    }
    if (j < count) s0 += double(row[j]) * double(row[j]);
    per_row[t] = s0 + s1;
  }
  double total = 0.0;
  for (double v : per_row) total += v;
  return total;
}

// ---------------------------------------------------------------------------------------------
// Riemannian Polak–Ribière+ CG with Armijo backtracking (ALGORITHMS.md §4.2).

double dot(const Soa& a, const Soa& b) {
  double s0 = 0.0, s1 = 0.0;
  const std::size_t total = a.data.size();
  std::size_t k = 0;
  for (; k + 2 <= total; k += 2) {
    s0 += a.data[k] * b.data[k];
    s1 += a.data[k + 1] * b.data[k + 1];
  }
  if (k < total) s0 += a.data[k] * b.data[k];
  return s0 + s1;
}

// out_i = normalize(x_i + α p_i); zero padding points stay zero.
void retractAll(const Soa& x, const Soa& p, double alpha, Soa& out) {
  const std::size_t count = x.size;
  for (std::size_t i = 0; i < count; ++i) out.set(i, retract(x.get(i), alpha * p.get(i)));
}

// v_i ← v_i − (v_i · x_i) x_i.
void transportAll(const Soa& x, Soa& v) {
  const std::size_t count = x.size;
  for (std::size_t i = 0; i < count; ++i) v.set(i, projectToTangent(x.get(i), v.get(i)));
}

double maxNorm(const Soa& v) {
  double best = 0.0;
  for (std::size_t i = 0; i < v.size; ++i) best = std::max(best, v.get(i).squaredNorm());
  return std::sqrt(best);
}

struct CgResult {
  double initial_stress = 0.0;
  double stress = 0.0;
  int iterations = 0;
};

// Minimises S_D over all points of `x` (in place) for at most `max_iterations` iterations.
CgResult conjugateGradient(const StressProblem& problem, Soa& x, int max_iterations, StressWorkspace& ws) {
  constexpr double kThetaMax = 0.2, kArmijo = 1e-4, kTolerance = 1e-6;
  constexpr int kRestartEvery = 50, kWindow = 5, kMaxTrials = 40;
  Soa g, p, x_new, g_new, g_old;
  g.resize(x.size);
  x_new = x;
  g_new.resize(x.size);
  double stress = evaluateStress(problem, x, &g, ws);
  CgResult result;
  result.initial_stress = stress;
  p = g;
  for (double& v : p.data) v = -v;
  double alpha_prev = 0.0, slope_prev = 0.0;
  std::vector<double> history;
  history.reserve(static_cast<std::size_t>(std::max(0, max_iterations)) + 1);
  history.push_back(stress);
  int since_restart = 0;
  for (int it = 0; it < max_iterations; ++it) {
    double slope = dot(g, p);
    if (!(slope < 0.0)) {  // not a descent direction: restart
      p = g;
      for (double& v : p.data) v = -v;
      slope = dot(g, p);
      since_restart = 0;
    }
    if (!(slope < 0.0) || stress <= 1e-300) break;
    const double p_max = maxNorm(p);
    if (!(p_max > 0.0)) break;
    // First step: the previous step scaled by the ratio of slopes (Nocedal & Wright, eq. 3.60),
    // at most θ_max for the point that moves most; backtracking by safeguarded quadratic
    // interpolation.
    double alpha = kThetaMax / p_max;
    if (alpha_prev > 0.0) alpha = std::min(alpha, alpha_prev * slope_prev / slope);
    double stress_new = stress;
    bool accepted = false;
    for (int h = 0; h < kMaxTrials; ++h) {
      retractAll(x, p, alpha, x_new);
      stress_new = evaluateStress(problem, x_new, &g_new, ws);
      if (stress_new <= stress + kArmijo * alpha * slope) {
        accepted = true;
        break;
      }
      const double curvature = stress_new - stress - slope * alpha;
      const double minimiser = -slope * alpha * alpha / (2.0 * curvature);
      alpha = curvature > 0.0 && std::isfinite(minimiser) ? std::clamp(minimiser, 0.1 * alpha, 0.5 * alpha) : 0.5 * alpha;
    }
    if (!accepted) {
      if (since_restart == 0) break;  // even steepest descent cannot decrease S: converged
      p = g;
      for (double& v : p.data) v = -v;
      since_restart = 0;
      alpha_prev = 0.0;
      continue;
    }
    slope_prev = slope;
    alpha_prev = alpha;
    // Transport the old gradient and direction to the new tangent planes; PR+ direction.
    g_old = g;
    transportAll(x_new, g_old);
    transportAll(x_new, p);
    const double old_norm = dot(g, g);
    double beta = 0.0;
    if (old_norm > 0.0) beta = std::max(0.0, (dot(g_new, g_new) - dot(g_new, g_old)) / old_norm);
    ++since_restart;
    if (since_restart >= kRestartEvery) {
      beta = 0.0;
      since_restart = 0;
    }
    for (std::size_t k = 0; k < p.data.size(); ++k) p.data[k] = -g_new.data[k] + beta * p.data[k];
    std::swap(x, x_new);
    std::swap(g, g_new);
    stress = stress_new;
    ++result.iterations;
    history.push_back(stress);
    if (history.size() > kWindow) {
      const double old = history[history.size() - 1 - kWindow];
      if (old - stress < kTolerance * old) break;
    }
  }
  result.stress = stress;
  return result;
}

// ---------------------------------------------------------------------------------------------
// Step 1: the references alone.

// Row-major n × n block of the references' mutual geodesics.
std::vector<float> referenceBlock(const ReferenceSet& refs) {
  const std::size_t n = refs.indices.size();
  std::vector<float> block(n * n);
  for (std::size_t t = 0; t < n; ++t) {
    const float* row = refs.row(t);
    for (std::size_t u = 0; u < n; ++u) block[t * n + u] = row[refs.indices[u]];
  }
  return block;
}

Eigen::Vector3d randomUnitVector(uint64_t stream, uint64_t k) {
  const double z = 2.0 * uniformAt(stream, 2 * k) - 1.0;
  const double phi = 2.0 * M_PI * uniformAt(stream, 2 * k + 1);
  const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
  return {r * std::cos(phi), r * std::sin(phi), z};
}

// Classical scaling on the sphere: for unit vectors x_t · x_u = cos δ_tu, so the top three
// eigenvectors of C = cos(min(δ, π)) (symmetrised), scaled by √λ, give the points; rows are
// normalised onto the sphere. Subspace iteration with 8 vectors and Rayleigh–Ritz (float C).
Soa classicalStart(const std::vector<float>& block, std::size_t n, double inv_scale, uint64_t seed) {
  Eigen::MatrixXf c(n, n);
  for (std::size_t t = 0; t < n; ++t)
    for (std::size_t u = 0; u < n; ++u) {
      const double delta = 0.5 * (double(block[t * n + u]) + double(block[u * n + t])) * inv_scale;
      c(t, u) = static_cast<float>(std::cos(std::min(delta, M_PI)));
    }
  const std::size_t k = std::min<std::size_t>(n, 8);  // n ≥ 3
  Eigen::MatrixXf q(n, k);
  const uint64_t stream = mix64(seed ^ 0xc1a551ca1ull);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < k; ++j) q(i, j) = static_cast<float>(uniformAt(stream, i * k + j) - 0.5);
  Eigen::MatrixXf basis;
  Eigen::MatrixXd ritz_vectors;
  Eigen::VectorXd ritz_values, previous = Eigen::VectorXd::Zero(3);
  for (int it = 0; it < 100; ++it) {
    Eigen::HouseholderQR<Eigen::MatrixXf> qr(q);
    basis = qr.householderQ() * Eigen::MatrixXf::Identity(n, k);
    q = c * basis;
    const Eigen::MatrixXd h = (basis.transpose() * q).cast<double>();
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(0.5 * (h + h.transpose()));
    ritz_vectors = eig.eigenvectors();
    ritz_values = eig.eigenvalues();  // ascending
    const Eigen::VectorXd top = ritz_values.tail(3);
    const bool converged = it > 2 && (top - previous).norm() <= 1e-6 * top.norm();
    previous = top;
    if (converged) break;
  }
  Soa points;
  points.resize(n);
  const Eigen::MatrixXd qd = basis.cast<double>();
  for (std::size_t i = 0; i < n; ++i) {
    Eigen::Vector3d v = Eigen::Vector3d::Zero();
    for (std::size_t d = 0; d < 3; ++d) {
      const std::size_t col = k - 1 - d;
      const double lambda = std::max(0.0, ritz_values(col));
      v(d) = std::sqrt(lambda) * qd.row(i).dot(ritz_vectors.col(col));
    }
    const double norm = v.norm();
    points.set(i, norm > 1e-12 ? Eigen::Vector3d(v / norm) : randomUnitVector(stream, i));
  }
  return points;
}

// The fraction of 2000 evenly spread directions within twice the mean nearest-reference arc of
// some reference: 1 when the references spread over the whole sphere, small when they crowd
// into a cap (the collapse of §4.3b).
double referenceCoverage(const Soa& points) {
  const std::size_t n = points.size;
  if (n < 2) return 0.0;
  double spacing = 0.0;
  for (std::size_t t = 0; t < n; ++t) {
    double best = -2.0;
    const Eigen::Vector3d a = points.get(t);
    for (std::size_t u = 0; u < n; ++u)
      if (u != t) best = std::max(best, a.dot(points.get(u)));
    spacing += std::acos(std::clamp(best, -1.0, 1.0));
  }
  spacing /= static_cast<double>(n);
  const double radius = 2.0 * spacing;
  if (radius >= M_PI) return 1.0;
  const double threshold = std::cos(radius);
  static const std::vector<Eigen::Vector3d> directions = fibonacciSphere(2000);
  std::size_t covered = 0;
  for (const Eigen::Vector3d& d : directions) {
    for (std::size_t t = 0; t < n; ++t)
      if (d.dot(points.get(t)) >= threshold) {
        ++covered;
        break;
      }
  }
  return static_cast<double>(covered) / static_cast<double>(directions.size());
}

constexpr double kCoverageNeeded = 0.99;

struct ReferenceMap {
  Soa points;
  double stress = std::numeric_limits<double>::infinity();  // n × n block stress
  double numerator = 0.0;                                   // its Σ (d − δ)²
  double scale = 1.0;
  double coverage = 0.0;
};

// Step 1 for every scale in `scales`, `starts` starts each (start 0 classical, the others
// random), best per scale kept. Runs are independent and go in parallel when there are enough.
std::vector<ReferenceMap> solveReferences(const std::vector<float>& block, std::size_t n,
                                          const std::vector<double>& scales, int starts, int max_iterations,
                                          uint64_t seed) {
  starts = std::max(1, starts);
  const std::size_t runs = scales.size() * static_cast<std::size_t>(starts);
  const double block_squares = sumOfSquares(block.data(), n, n, n);
  std::vector<uint32_t> identity(n);
  std::iota(identity.begin(), identity.end(), 0u);
  std::vector<ReferenceMap> results(runs);
  const bool outer = runs >= static_cast<std::size_t>(omp_get_max_threads()) && runs > 1;
#pragma omp parallel for schedule(dynamic, 1) if (outer)
  for (std::size_t r = 0; r < runs; ++r) {
    const std::size_t candidate = r / static_cast<std::size_t>(starts);
    const int start = static_cast<int>(r % static_cast<std::size_t>(starts));
    const double scale = scales[candidate];
    StressProblem problem;
    problem.rows = block.data();
    problem.stride = n;
    problem.refs = identity.data();
    problem.n = n;
    problem.count = n;
    problem.inv_scale = 1.0 / scale;
    problem.inv_z = block_squares > 0.0 ? scale * scale / block_squares : 1.0;
    problem.parallel = !outer;
    ReferenceMap& map = results[r];
    map.scale = scale;
    if (start == 0) {
      map.points = classicalStart(block, n, problem.inv_scale, seed);
    } else {
      map.points.resize(n);
      const uint64_t stream = mix64(seed * kGolden + 0x5eedull + static_cast<uint64_t>(start));
      for (std::size_t t = 0; t < n; ++t) map.points.set(t, randomUnitVector(stream, t));
    }
    StressWorkspace ws;
    map.stress = conjugateGradient(problem, map.points, max_iterations, ws).stress;
    map.numerator = map.stress / problem.inv_z;
  }
  std::vector<ReferenceMap> best(scales.size());
  for (std::size_t r = 0; r < runs; ++r) {
    const std::size_t candidate = r / static_cast<std::size_t>(starts);
    if (results[r].stress < best[candidate].stress) best[candidate] = std::move(results[r]);
  }
  for (ReferenceMap& map : best) map.coverage = referenceCoverage(map.points);
  return best;
}

// The candidate scales ρ for options.scale (§4.3): A, B, or the ten factors 0.6..1.5 of A for D.
std::vector<double> scaleCandidates(GeodesicScale choice, const std::vector<float>& row_max) {
  const double scale_a = *std::max_element(row_max.begin(), row_max.end()) / M_PI;
  if (choice == GeodesicScale::kFarthestPair) return {scale_a};
  if (choice == GeodesicScale::kMedianEccentricity) {
    std::vector<float> sorted = row_max;
    std::sort(sorted.begin(), sorted.end());
    const std::size_t m = sorted.size();
    const double median = m % 2 ? sorted[m / 2] : 0.5 * (double(sorted[m / 2 - 1]) + double(sorted[m / 2]));
    return {median / M_PI};
  }
  std::vector<double> scales;
  for (int k = 0; k <= 9; ++k) scales.push_back((0.6 + 0.1 * k) * scale_a);
  return scales;
}

// D's rule: the least step-1 stress among the maps whose coverage passes; when none passes,
// the best coverage (then the least stress). A single candidate is returned as it is.
ReferenceMap chooseReferenceMap(std::vector<ReferenceMap> maps) {
  std::size_t chosen = maps.size();
  for (std::size_t k = 0; k < maps.size(); ++k)
    if (maps[k].coverage >= kCoverageNeeded && (chosen == maps.size() || maps[k].stress < maps[chosen].stress))
      chosen = k;
  if (chosen == maps.size()) {
    chosen = 0;
    for (std::size_t k = 1; k < maps.size(); ++k)
      if (maps[k].coverage > maps[chosen].coverage ||
          (maps[k].coverage == maps[chosen].coverage && maps[k].stress < maps[chosen].stress))
        chosen = k;
  }
  return std::move(maps[chosen]);
}

// ---------------------------------------------------------------------------------------------
// Steps 2 and 3: one surfel at a time against fixed references.

// The reference images and what the weighting needs.
struct FixedReferences {
  std::size_t n = 0, padded = 0;
  std::vector<double> x, y, z;   // padded with zero vectors
  std::vector<double> radius;    // R_t of §3.3 (input units)
  Eigen::Vector3d get(std::size_t t) const { return {x[t], y[t], z[t]}; }
};

FixedReferences fixReferences(const Soa& points, const std::vector<float>& block, std::size_t n) {
  FixedReferences f;
  f.n = n;
  f.padded = (n + kPad - 1) / kPad * kPad;
  f.x.assign(f.padded, 0.0);
  f.y.assign(f.padded, 0.0);
  f.z.assign(f.padded, 0.0);
  for (std::size_t t = 0; t < n; ++t) {
    f.x[t] = points.x()[t];
    f.y[t] = points.y()[t];
    f.z[t] = points.z()[t];
  }
  // R_t: the geodesic radius around reference t containing NW = min(19, n − 1) others.
  const std::size_t nw = std::min<std::size_t>(19, n - 1);
  f.radius.assign(n, 0.0);
  std::vector<float> others;
  for (std::size_t t = 0; t < n; ++t) {
    others.clear();
    for (std::size_t u = 0; u < n; ++u)
      if (u != t) others.push_back(block[t * n + u]);
    std::nth_element(others.begin(), others.begin() + (nw - 1), others.end());
    f.radius[t] = double(others[nw - 1]) * (1.0 + 1e-6);
  }
  return f;
}

// §3.3: x_j = normalize(Σ_t W_t x_t), W_t = [(R_t − g_t)_+ / (R_t g_t)]²; a surfel at a
// reference maps onto it; without weight (or a vanishing sum) the 3 nearest references, 1/g².
Eigen::Vector3d weightedStart(const FixedReferences& refs, const float* g) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  double total = 0.0;
  for (std::size_t t = 0; t < refs.n; ++t) {
    const double d = g[t], r = refs.radius[t];
    if (d <= 0.0) return refs.get(t);
    if (d >= r || r <= 0.0) continue;
    const double w = (r - d) / (r * d);
    sum += (w * w) * refs.get(t);
    total += w * w;
  }
  if (total > 0.0 && sum.norm() > 1e-9 * total) return sum.normalized();
  // The three nearest references (lowest index on ties), weights 1/g².
  std::size_t nearest[3] = {0, 0, 0};
  double nearest_g[3] = {std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
                         std::numeric_limits<double>::infinity()};
  for (std::size_t t = 0; t < refs.n; ++t) {
    double d = g[t];
    std::size_t i = t;
    for (int q = 0; q < 3; ++q)
      if (d < nearest_g[q]) {
        std::swap(d, nearest_g[q]);
        std::swap(i, nearest[q]);
      }
  }
  sum.setZero();
  for (int q = 0; q < 3 && q < static_cast<int>(refs.n); ++q) sum += refs.get(nearest[q]) / (nearest_g[q] * nearest_g[q]);
  return sum.norm() > 0.0 ? Eigen::Vector3d(sum.normalized()) : refs.get(nearest[0]);
}

struct LmSums {
  double cost = 0.0, h11 = 0.0, h12 = 0.0, h22 = 0.0, g1 = 0.0, g2 = 0.0;
};

// Residuals r_t = d(x_t, x) − δ_t and the Gauss–Newton normal equations in the tangent basis
// (e1, e2) at x: with a = x_t · e1, b = x_t · e2, s = √(a² + b²), J_t = −(a, b)/s (§4.2).
// Reference arrays and g are padded to a multiple of kPad (zero points, zero distances).
template <class V>
[[gnu::always_inline]] inline LmSums lmKernel(const double* rx, const double* ry, const double* rz, const float* g,
                                              std::size_t padded, double inv_scale, const double* x,
                                              const double* e1, const double* e2) {
  const V x0 = splat<V>(x[0]), x1 = splat<V>(x[1]), x2 = splat<V>(x[2]);
  const V a0 = splat<V>(e1[0]), a1 = splat<V>(e1[1]), a2 = splat<V>(e1[2]);
  const V b0 = splat<V>(e2[0]), b1 = splat<V>(e2[1]), b2 = splat<V>(e2[2]);
  const V inv = splat<V>(inv_scale);
  V cost = splat<V>(0.0), h11 = cost, h12 = cost, h22 = cost, g1 = cost, g2 = cost;
  for (std::size_t t = 0; t < padded; t += kWidthOf<V>) {
    const V X = loadLanes<V>(rx + t), Y = loadLanes<V>(ry + t), Z = loadLanes<V>(rz + t);
    const V c = X * x0 + Y * x1 + Z * x2;
    const V a = X * a0 + Y * a1 + Z * a2;
    const V b = X * b0 + Y * b1 + Z * b2;
    const V s = sqrtLanes(a * a + b * b);
    V inv_s;
    const V r = arcLanes<true>(s, c, &inv_s) - loadFloatLanes<V>(g + t) * inv;
    const V ja = -a * inv_s, jb = -b * inv_s;
    cost += r * r;
    h11 += ja * ja;
    h12 += ja * jb;
    h22 += jb * jb;
    g1 += ja * r;
    g2 += jb * r;
  }
  return {sumLanes(cost), sumLanes(h11), sumLanes(h12), sumLanes(h22), sumLanes(g1), sumLanes(g2)};
}

#define SURFELWAVE_LM_PARAMS                                                                                  \
  const double *rx, const double *ry, const double *rz, const float *g, std::size_t padded, double inv_scale, \
      const double *x, const double *e1, const double *e2
#define SURFELWAVE_LM_ARGS rx, ry, rz, g, padded, inv_scale, x, e1, e2

LmSums lmSums2(SURFELWAVE_LM_PARAMS) { return lmKernel<V2>(SURFELWAVE_LM_ARGS); }
#if SURFELWAVE_AVX2
__attribute__((target("avx2,fma"))) LmSums lmSums4(SURFELWAVE_LM_PARAMS) { return lmKernel<V4>(SURFELWAVE_LM_ARGS); }
#endif
LmSums lmSums(SURFELWAVE_LM_PARAMS) {
#if SURFELWAVE_AVX2
  if (haveAvx2()) return lmSums4(SURFELWAVE_LM_ARGS);
#endif
  return lmSums2(SURFELWAVE_LM_ARGS);
}

LmSums lmAt(const FixedReferences& refs, const float* g, double inv_scale, const Eigen::Vector3d& x,
            const Eigen::Vector3d& e1, const Eigen::Vector3d& e2) {
  return lmSums(refs.x.data(), refs.y.data(), refs.z.data(), g, refs.padded, inv_scale, x.data(), e1.data(),
                e2.data());
}

// Levenberg–Marquardt for one point; returns the point and its costs before and after.
constexpr int kLmEvaluations = 12;
Eigen::Vector3d refinePoint(const FixedReferences& refs, const float* g, double inv_scale, Eigen::Vector3d x,
                            double* cost_before, double* cost_after) {
  constexpr double kMaxStep = 0.5;  // rad
  Eigen::Vector3d e1, e2;
  tangentBasis(x, e1, e2);
  LmSums current = lmAt(refs, g, inv_scale, x, e1, e2);
  *cost_before = current.cost;
  double lambda = 1e-3;
  for (int evaluation = 1; evaluation < kLmEvaluations; ++evaluation) {
    const double mu = lambda * 0.5 * (current.h11 + current.h22);
    const double h11 = current.h11 + mu, h22 = current.h22 + mu, h12 = current.h12;
    const double det = h11 * h22 - h12 * h12;
    if (!(det > 0.0)) break;
    double d1 = -(h22 * current.g1 - h12 * current.g2) / det;
    double d2 = -(h11 * current.g2 - h12 * current.g1) / det;
    const double length = std::hypot(d1, d2);
    if (!(length > 1e-13)) break;
    if (length > kMaxStep) {
      d1 *= kMaxStep / length;
      d2 *= kMaxStep / length;
    }
    const Eigen::Vector3d y = retract(x, d1 * e1 + d2 * e2);
    Eigen::Vector3d f1, f2;
    tangentBasis(y, f1, f2);
    const LmSums trial = lmAt(refs, g, inv_scale, y, f1, f2);
    if (trial.cost < current.cost) {
      const bool small = current.cost - trial.cost <= 1e-9 * current.cost;
      x = y;
      e1 = f1;
      e2 = f2;
      current = trial;
      lambda = std::max(lambda * 0.2, 1e-9);
      if (small) break;
    } else {
      lambda *= 10.0;
      if (lambda > 1e8) break;
    }
  }
  *cost_after = current.cost;
  return x;
}

// Columns `columns` (surfel indices) of the rows, a chunk at a time, transposed per surfel
// into `buffer` (padded with zeros): calls visit(k, column_k_geodesics).
template <class Visit>
void forColumns(const float* rows, std::size_t stride, std::size_t n, std::size_t padded,
                const std::vector<uint32_t>& columns, Visit&& visit) {
  constexpr std::size_t kChunk = 64;
  const std::size_t chunks = (columns.size() + kChunk - 1) / kChunk;
#pragma omp parallel if (columns.size() * n >= kParallelPairs / 4)
  {
    std::vector<float> buffer(kChunk * padded, 0.0f);
#pragma omp for schedule(dynamic, 4)
    for (std::size_t c = 0; c < chunks; ++c) {
      const std::size_t k0 = c * kChunk, m = std::min(kChunk, columns.size() - k0);
      for (std::size_t t = 0; t < n; ++t) {
        const float* row = rows + t * stride;
        for (std::size_t q = 0; q < m; ++q) buffer[q * padded + t] = row[columns[k0 + q]];
      }
      for (std::size_t q = 0; q < m; ++q) visit(k0 + q, buffer.data() + q * padded);
    }
  }
}

// ---------------------------------------------------------------------------------------------

Status validate(const ReferenceSet& refs, std::size_t min_refs) {
  const std::size_t n = refs.indices.size();
  if (n < min_refs)
    return Status(ErrorCode::kInvalidArgument, "spherical MDS needs at least " + std::to_string(min_refs) +
                                                   " references, got " + std::to_string(n));
  if (refs.distances.size() % n != 0)
    return Status(ErrorCode::kInvalidArgument, "reference distances: " + std::to_string(refs.distances.size()) +
                                                   " values are not " + std::to_string(n) + " rows");
  const std::size_t count = refs.surfelCount();
  if (count < n)
    return Status(ErrorCode::kInvalidArgument, "fewer surfels (" + std::to_string(count) + ") than references (" +
                                                   std::to_string(n) + ")");
  for (std::size_t t = 0; t < n; ++t)
    if (refs.indices[t] >= count)
      return Status(ErrorCode::kIndexOutOfRange, "reference " + std::to_string(t) + " names surfel " +
                                                     std::to_string(refs.indices[t]) + " of " + std::to_string(count));
  return Status();
}

// Per-row maxima; fails on a non-finite or negative distance (a disconnected graph).
Status rowMaxima(const ReferenceSet& refs, std::vector<float>& row_max) {
  const std::size_t n = refs.indices.size(), count = refs.surfelCount();
  row_max.assign(n, 0.0f);
  std::vector<int64_t> bad(n, -1);
#pragma omp parallel for schedule(static) if (n * count >= kParallelPairs)
  for (std::size_t t = 0; t < n; ++t) {
    const float* row = refs.row(t);
    float best = 0.0f;
    for (std::size_t j = 0; j < count; ++j) {
      if (!(row[j] >= 0.0f && row[j] <= std::numeric_limits<float>::max())) {
        bad[t] = static_cast<int64_t>(j);
        break;
      }
      best = std::max(best, row[j]);
    }
    row_max[t] = best;
  }
  for (std::size_t t = 0; t < n; ++t)
    if (bad[t] >= 0)
      return Status(ErrorCode::kDisconnected, "reference " + std::to_string(t) + " (surfel " +
                                                  std::to_string(refs.indices[t]) + ") has no finite distance to surfel " +
                                                  std::to_string(bad[t]));
  if (*std::max_element(row_max.begin(), row_max.end()) <= 0.0f)
    return Status(ErrorCode::kInvalidArgument, "all reference distances are zero");
  return Status();
}

std::vector<uint32_t> nonReferences(const ReferenceSet& refs) {
  const std::size_t count = refs.surfelCount();
  std::vector<uint8_t> is_ref(count, 0);
  for (uint32_t i : refs.indices) is_ref[i] = 1;
  std::vector<uint32_t> others;
  others.reserve(count);
  for (uint32_t j = 0; j < count; ++j)
    if (!is_ref[j]) others.push_back(j);
  return others;
}

Eigen::Matrix3d randomRotation(uint64_t seed) {
  const uint64_t stream = mix64(seed ^ 0x707a7e5ull);
  const double u1 = uniformAt(stream, 0), u2 = uniformAt(stream, 1), u3 = uniformAt(stream, 2);
  const Eigen::Quaterniond q(std::sqrt(u1) * std::cos(2 * M_PI * u3), std::sqrt(1 - u1) * std::sin(2 * M_PI * u2),
                             std::sqrt(1 - u1) * std::cos(2 * M_PI * u2), std::sqrt(u1) * std::sin(2 * M_PI * u3));
  return q.normalized().toRotationMatrix();
}

double elapsedMs(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

StressProblem fullProblem(const ReferenceSet& refs, double scale, double squares) {
  StressProblem problem;
  problem.rows = refs.distances.data();
  problem.stride = refs.surfelCount();
  problem.refs = refs.indices.data();
  problem.n = refs.indices.size();
  problem.count = refs.surfelCount();
  problem.inv_scale = 1.0 / scale;
  problem.inv_z = squares > 0.0 ? scale * scale / squares : 1.0;
  return problem;
}

}  // namespace

// ---------------------------------------------------------------------------------------------

double sphericalStress(const ReferenceSet& refs, const SpherePoints& sphere, double scale) {
  assert(!refs.indices.empty() && sphere.size() == refs.surfelCount() && scale > 0.0);
  const StressProblem problem =
      fullProblem(refs, scale, sumOfSquares(refs.distances.data(), refs.surfelCount(), refs.indices.size(),
                                            refs.surfelCount()));
  StressWorkspace ws;
  return evaluateStress(problem, toSoa(sphere), nullptr, ws);
}

void sphericalStressGradient(const ReferenceSet& refs, const SpherePoints& sphere, double scale,
                             std::vector<Eigen::Vector3d>& gradient) {
  assert(!refs.indices.empty() && sphere.size() == refs.surfelCount() && scale > 0.0);
  const StressProblem problem =
      fullProblem(refs, scale, sumOfSquares(refs.distances.data(), refs.surfelCount(), refs.indices.size(),
                                            refs.surfelCount()));
  StressWorkspace ws;
  Soa g;
  evaluateStress(problem, toSoa(sphere), &g, ws);
  gradient = fromSoa(g);
}

Result<SpherePoints> sphericalMds(const ReferenceSet& refs, const SphericalMdsOptions& options,
                                  SphericalMdsReport* report) {
  const auto start = std::chrono::steady_clock::now();
  if (Status s = validate(refs, 3); !s.ok()) return s;
  std::vector<float> row_max;
  if (Status s = rowMaxima(refs, row_max); !s.ok()) return s;
  const std::size_t n = refs.indices.size(), count = refs.surfelCount();
  SphericalMdsReport local;
  SphericalMdsReport& rep = report ? *report : local;
  rep = SphericalMdsReport();

  // Step 1.
  const std::vector<float> block = referenceBlock(refs);
  ReferenceMap map = chooseReferenceMap(solveReferences(block, n, scaleCandidates(options.scale, row_max),
                                                       options.starts, options.max_iterations, options.seed));
  rep.scale = map.scale;
  rep.coverage = map.coverage;
  rep.stress.push_back({"references", map.stress});
  const double squares = sumOfSquares(refs.distances.data(), count, n, count);
  const StressProblem problem = fullProblem(refs, map.scale, squares);

  // Steps 2 and 3.
  Soa points;
  points.resize(count);
  for (std::size_t t = 0; t < n; ++t) points.set(refs.indices[t], map.points.get(t));
  const FixedReferences fixed = fixReferences(map.points, block, n);
  const std::vector<uint32_t> others = nonReferences(refs);
  std::vector<double> before(others.size()), after(others.size());
  forColumns(refs.distances.data(), count, n, fixed.padded, others, [&](std::size_t k, const float* g) {
    const Eigen::Vector3d x0 = weightedStart(fixed, g);
    points.set(others[k], refinePoint(fixed, g, problem.inv_scale, x0, &before[k], &after[k]));
  });
  double sum_before = map.numerator, sum_after = map.numerator;
  for (std::size_t k = 0; k < others.size(); ++k) {
    sum_before += before[k];
    sum_after += after[k];
  }
  rep.stress.push_back({"initial", sum_before * problem.inv_z});
  rep.stress.push_back({"separable", sum_after * problem.inv_z});

  // Steps 4 and 5.
  if (options.relax_all && options.relax_iterations > 0 &&
      !(options.skip_relaxation && options.skip_relaxation(fromSoa(points)))) {
    StressWorkspace ws;
    const CgResult relaxed = conjugateGradient(problem, points, options.relax_iterations, ws);
    rep.stress.back().stress = relaxed.initial_stress;  // the same S_D, by the pass CG compares with
    rep.stress.push_back({"relaxed", relaxed.stress});
    Soa rotated = points;
    const Eigen::Matrix3d rotation = randomRotation(options.seed);
    for (std::size_t i = 0; i < count; ++i) rotated.set(i, (rotation * points.get(i)).normalized());
    const CgResult restarted = conjugateGradient(problem, rotated, options.relax_iterations, ws);
    if (restarted.stress < relaxed.stress) {
      points = std::move(rotated);
      rep.stress.push_back({"restart", restarted.stress});
    } else {
      rep.stress.push_back({"restart", relaxed.stress});
    }
  }
  rep.ms = elapsedMs(start);
  return fromSoa(points);
}

Result<SpherePoints> baselineSphericalMds(const ReferenceSet& refs, const SphericalMdsOptions& options,
                                          SphericalMdsReport* report) {
  const auto start = std::chrono::steady_clock::now();
  if (Status s = validate(refs, 3); !s.ok()) return s;
  std::vector<float> row_max;
  if (Status s = rowMaxima(refs, row_max); !s.ok()) return s;
  const std::size_t n = refs.indices.size(), count = refs.surfelCount();
  SphericalMdsReport local;
  SphericalMdsReport& rep = report ? *report : local;
  rep = SphericalMdsReport();
  const std::vector<float> block = referenceBlock(refs);

  // The scale, and a first map, from the first m references (an FPS prefix is itself an FPS).
  constexpr std::size_t kPrefix = 200;
  const std::size_t m = std::min(n, kPrefix);
  std::vector<float> prefix_block(m * m);
  for (std::size_t t = 0; t < m; ++t)
    for (std::size_t u = 0; u < m; ++u) prefix_block[t * m + u] = block[t * n + u];
  ReferenceMap map = chooseReferenceMap(solveReferences(prefix_block, m, scaleCandidates(options.scale, row_max),
                                                       options.starts, options.max_iterations, options.seed));
  const double scale = map.scale;

  if (n > m) {
    // Starts for all n: the prefix map extended by the §3.3 weighting and per-point LM against
    // the prefix, and classical scaling of the whole block; CG on the n × n block from each.
    Soa extended;
    extended.resize(n);
    for (std::size_t t = 0; t < m; ++t) extended.set(t, map.points.get(t));
    const FixedReferences fixed = fixReferences(map.points, prefix_block, m);
    std::vector<uint32_t> columns(n - m);
    std::iota(columns.begin(), columns.end(), static_cast<uint32_t>(m));
    forColumns(block.data(), n, m, fixed.padded, columns, [&](std::size_t k, const float* g) {
      const Eigen::Vector3d x0 = weightedStart(fixed, g);
      double a = 0.0, b = 0.0;
      extended.set(columns[k], refinePoint(fixed, g, 1.0 / scale, x0, &a, &b));
    });
    std::vector<uint32_t> identity(n);
    std::iota(identity.begin(), identity.end(), 0u);
    StressProblem problem;
    problem.rows = block.data();
    problem.stride = n;
    problem.refs = identity.data();
    problem.n = n;
    problem.count = n;
    problem.inv_scale = 1.0 / scale;
    const double block_squares = sumOfSquares(block.data(), n, n, n);
    problem.inv_z = block_squares > 0.0 ? scale * scale / block_squares : 1.0;
    StressWorkspace ws;
    const double extended_stress = conjugateGradient(problem, extended, options.max_iterations, ws).stress;
    Soa classical = classicalStart(block, n, problem.inv_scale, options.seed);
    const double classical_stress = conjugateGradient(problem, classical, options.max_iterations, ws).stress;
    map.points = classical_stress < extended_stress ? std::move(classical) : std::move(extended);
    map.stress = std::min(classical_stress, extended_stress);
    map.coverage = referenceCoverage(map.points);
  }
  rep.scale = scale;
  rep.coverage = map.coverage;
  rep.stress.push_back({"references", map.stress});

  // Every other surfel interpolated by the §3.3 weighting of the reference images.
  Soa points;
  points.resize(count);
  for (std::size_t t = 0; t < n; ++t) points.set(refs.indices[t], map.points.get(t));
  const FixedReferences fixed = fixReferences(map.points, block, n);
  const std::vector<uint32_t> others = nonReferences(refs);
  forColumns(refs.distances.data(), count, n, fixed.padded, others,
             [&](std::size_t k, const float* g) { points.set(others[k], weightedStart(fixed, g)); });
  const StressProblem problem = fullProblem(refs, scale, sumOfSquares(refs.distances.data(), count, n, count));
  StressWorkspace ws;
  rep.stress.push_back({"initial", evaluateStress(problem, points, nullptr, ws)});
  rep.ms = elapsedMs(start);
  return fromSoa(points);
}

}  // namespace surfelwave
