// Schröder & Sweldens, "Spherical wavelets" (SIGGRAPH 1995), as ALGORITHMS.md §1.2–1.3 states
// it: the butterfly predict (w = 1/16: weights 1/2, 1/8, −1/16) and the lifted update that gives
// every wavelet a vanishing integral, s_{j,v,m} = I_{j+1,m} / (2 I_{j,v}), with the integrals
// I_{j,k} kept per level and computed fine → coarse from the finest level's spherical triangle
// areas (Van Oosterom–Strackee), i.e. neither of FreeSurfer's slips of §0.9 (coarsest-level
// integrals in every level's weights; unit integrals at the finest level) nor Hawkins' 1/4 for
// the apex weight. Level weights (§2.6) are measured by synthesising one unit coefficient per
// band. Departures: none from §1; Zorin's valence-5 stencil (§1.4) is not used.
//
// Measured property of the grid, not of this code: on the geodesic-midpoint icosphere the
// butterfly mispredicts the grid's own vertex positions by an O(h) tangential offset, so smooth
// signals give coefficients that only halve per finer level (max) — see the tests.
//
// Determinism: predict writes each odd row from even rows only, and the update gathers, for every
// even vertex, its 5 or 6 incident odd rows in a fixed order, so each output is one fixed
// expression whatever the thread count (and whatever the column grouping: each column's arithmetic
// is the same).
#include "transform/spherical_wavelet.h"

#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>
#include <cstddef>
#include <mutex>
#include <span>

namespace surfelwave {
namespace {

// Loops shorter than this run on one thread: a whole level-7 grid (3 channels) is transformed in
// 1–2 ms per direction on one core, while on a loaded machine one fork/join can cost a scheduler
// time slice (measured: 2 threads made level 7 10× slower on 2 busy cores). Levels ≥ 8 have
// loops above this size.
constexpr std::ptrdiff_t kParallelMin = 1 << 18;
// Columns transformed together.
constexpr Eigen::Index kColumnGroup = 4;

// First gather entry of even vertex v: base vertices have 5 incident edges, all others 6.
inline std::ptrdiff_t updateBegin(std::ptrdiff_t v) { return v < 12 ? 5 * v : 60 + 6 * (v - 12); }
inline int updateCount(std::ptrdiff_t v) { return v < 12 ? 5 : 6; }

// The butterfly prediction of an odd vertex from the even values x (§1.2).
inline double predict(const OddVertexStencil& s, const double* x) {
  return 0.5 * (x[s.v0] + x[s.v1]) + 0.125 * (x[s.f0] + x[s.f1]) -
         0.0625 * ((x[s.w[0]] + x[s.w[1]]) + (x[s.w[2]] + x[s.w[3]]));
}

// Σ_i s_{v,i} γ_{m_i} over the gather list of even vertex v, for N columns x + c·stride.
template <int N>
inline void updateDeltas(const int32_t* rows, const double* weights, std::ptrdiff_t v, const double* x,
                         std::ptrdiff_t stride, double* delta) {
  const std::ptrdiff_t begin = updateBegin(v);
  for (int c = 0; c < N; ++c) delta[c] = 0.0;
  for (int i = 0; i < updateCount(v); ++i) {
    const double s = weights[begin + i];
    const int32_t m = rows[begin + i];
    for (int c = 0; c < N; ++c) delta[c] += s * x[c * stride + m];
  }
}

// Spherical area of the triangle (a, b, c) of unit vectors (Van Oosterom & Strackee 1983).
inline double sphericalArea(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const double triple = std::abs(a.dot(b.cross(c)));
  return 2.0 * std::atan2(triple, 1.0 + a.dot(b) + b.dot(c) + c.dot(a));
}

// I_{J,k}: a third of the area of each finest triangle goes to each of its corners. Areas are
// computed in parallel in blocks, then scattered in triangle order (deterministic).
std::vector<double> finestIntegrals(const Icosphere& sphere) {
  const int level = sphere.level();
  const auto& vertices = sphere.vertices();
  const auto& triangles = sphere.triangles(level);
  std::vector<double> integral(Icosphere::vertexCount(level), 0.0);
  const std::ptrdiff_t count = static_cast<std::ptrdiff_t>(triangles.size());
  constexpr std::ptrdiff_t kBlock = 1 << 18;
  std::vector<double> area(static_cast<std::size_t>(std::min(count, kBlock)));
  for (std::ptrdiff_t begin = 0; begin < count; begin += kBlock) {
    const std::ptrdiff_t n = std::min(kBlock, count - begin);
#pragma omp parallel for schedule(static) if (n >= kParallelMin)
    for (std::ptrdiff_t i = 0; i < n; ++i) {
      const auto& t = triangles[begin + i];
      area[i] = sphericalArea(vertices[t[0]], vertices[t[1]], vertices[t[2]]) / 3.0;
    }
    for (std::ptrdiff_t i = 0; i < n; ++i)
      for (int32_t corner : triangles[begin + i]) integral[corner] += area[i];
  }
  return integral;
}

// The level-j odd vertex (row V_j + k) nearest the centre of level-0 triangle 0, lowest index
// among those within 1e-12 of the best (the nearest ones are symmetric images of one another).
std::ptrdiff_t genericOddVertex(const Icosphere& sphere, int j) {
  const auto& v = sphere.vertices();
  const auto& t = sphere.triangles(0)[0];
  const Eigen::Vector3d centre = (v[t[0]] + v[t[1]] + v[t[2]]).normalized();
  const std::ptrdiff_t begin = static_cast<std::ptrdiff_t>(Icosphere::vertexCount(j));
  const std::ptrdiff_t end = static_cast<std::ptrdiff_t>(Icosphere::vertexCount(j + 1));
  double best = -2.0;
  for (std::ptrdiff_t i = begin; i < end; ++i) best = std::max(best, v[i].dot(centre));
  for (std::ptrdiff_t i = begin; i < end; ++i)
    if (v[i].dot(centre) >= best - 1e-12) return i;
  return begin;
}

}  // namespace

SphericalWavelet::SphericalWavelet(std::shared_ptr<const Icosphere> sphere)
    : sphere_(std::move(sphere)), level_(sphere_->level()) {
  const int levels = level_;
  integrals_.resize(levels + 1);
  integrals_[levels] = finestIntegrals(*sphere_);
  // Coarser integrals: I_{j,k} = I_{j+1,k} + Σ_m (predict weight of k in P_m) I_{j+1,m}.
  for (int j = levels - 1; j >= 0; --j) {
    const std::size_t vj = Icosphere::vertexCount(j);
    const std::vector<double>& fine = integrals_[j + 1];
    std::vector<double>& coarse = integrals_[j];
    coarse.assign(fine.begin(), fine.begin() + static_cast<std::ptrdiff_t>(vj));
    const auto stencils = sphere_->stencils(j);
    for (std::size_t k = 0; k < stencils.size(); ++k) {
      const OddVertexStencil& s = stencils[k];
      const double im = fine[vj + k];
      coarse[s.v0] += 0.5 * im;
      coarse[s.v1] += 0.5 * im;
      coarse[s.f0] += 0.125 * im;
      coarse[s.f1] += 0.125 * im;
      for (int32_t w : s.w) coarse[w] -= 0.0625 * im;
    }
  }

  // Update gather lists in ascending odd row, with the weights s_{j,v,m}.
  update_row_.resize(levels);
  update_weight_.resize(levels);
  for (int j = 0; j < levels; ++j) {
    const std::size_t vj = Icosphere::vertexCount(j);
    const auto stencils = sphere_->stencils(j);
    std::vector<int32_t>& rows = update_row_[j];
    std::vector<double>& weights = update_weight_[j];
    rows.assign(2 * stencils.size(), -1);
    weights.assign(2 * stencils.size(), 0.0);
    std::vector<uint8_t> filled(vj, 0);
    for (std::size_t k = 0; k < stencils.size(); ++k) {
      const double im = integrals_[j + 1][vj + k];
      for (int32_t v : {stencils[k].v0, stencils[k].v1}) {
        assert(filled[v] < updateCount(v));
        const std::ptrdiff_t slot = updateBegin(v) + filled[v]++;
        rows[slot] = static_cast<int32_t>(vj + k);
        weights[slot] = im / (2.0 * integrals_[j][v]);
      }
    }
  }

  // Basis norms: synthesise one unit coefficient per band and take its area-weighted L2 norm.
  const std::size_t rows = Icosphere::vertexCount(levels);
  basis_norms_.assign(rows, 0.0);
  Eigen::MatrixXd unit(static_cast<Eigen::Index>(rows), 1);
  const std::vector<double>& area = integrals_[levels];
  for (int band = 0; band <= levels; ++band) {
    const std::ptrdiff_t row = band == 0 ? 0 : genericOddVertex(*sphere_, band - 1);
    unit.setZero();
    unit(row, 0) = 1.0;
    inverse(unit);
    const double* f = unit.data();
    double sum = 0.0;
    for (std::size_t k = 0; k < rows; ++k) sum += area[k] * f[k] * f[k];
    const std::size_t begin = band == 0 ? 0 : Icosphere::vertexCount(band - 1);
    std::fill(basis_norms_.begin() + static_cast<std::ptrdiff_t>(begin),
              basis_norms_.begin() + static_cast<std::ptrdiff_t>(Icosphere::vertexCount(band)), std::sqrt(sum));
  }
}

std::shared_ptr<const SphericalWavelet> SphericalWavelet::get(int level) {
  assert(level >= 0 && level <= Icosphere::kMaxLevel);
  static std::array<std::mutex, Icosphere::kMaxLevel + 1> guards;
  static std::array<std::shared_ptr<const SphericalWavelet>, Icosphere::kMaxLevel + 1> cache;
  std::lock_guard<std::mutex> lock(guards[level]);
  if (!cache[level]) cache[level] = std::make_shared<const SphericalWavelet>(Icosphere::get(level));
  return cache[level];
}

const std::vector<double>& SphericalWavelet::integrals(int j) const {
  assert(j >= 0 && j <= level_);
  return integrals_[j];
}

namespace {

// One level of analysis or synthesis on N columns at once (x + c·stride, c < N): the stencil and
// gather lists are read once for all N, which measured 15–20 % faster than one column at a time
// at level 7 and saves memory traffic at the large levels.
template <int N>
void forwardLevelOf(std::span<const OddVertexStencil> stencils, const int32_t* rows, const double* weights,
                    std::ptrdiff_t even, double* x, std::ptrdiff_t stride) {
  const std::ptrdiff_t odd = static_cast<std::ptrdiff_t>(stencils.size());
  const OddVertexStencil* st = stencils.data();
#pragma omp parallel for schedule(static) if (odd >= kParallelMin)
  for (std::ptrdiff_t k = 0; k < odd; ++k)
    for (int c = 0; c < N; ++c) x[c * stride + even + k] -= predict(st[k], x + c * stride);
#pragma omp parallel for schedule(static) if (even >= kParallelMin)
  for (std::ptrdiff_t v = 0; v < even; ++v) {
    double delta[N];
    updateDeltas<N>(rows, weights, v, x, stride, delta);
    for (int c = 0; c < N; ++c) x[c * stride + v] += delta[c];
  }
}

template <int N>
void inverseLevelOf(std::span<const OddVertexStencil> stencils, const int32_t* rows, const double* weights,
                    std::ptrdiff_t even, double* x, std::ptrdiff_t stride) {
  const std::ptrdiff_t odd = static_cast<std::ptrdiff_t>(stencils.size());
  const OddVertexStencil* st = stencils.data();
#pragma omp parallel for schedule(static) if (even >= kParallelMin)
  for (std::ptrdiff_t v = 0; v < even; ++v) {
    double delta[N];
    updateDeltas<N>(rows, weights, v, x, stride, delta);
    for (int c = 0; c < N; ++c) x[c * stride + v] -= delta[c];
  }
#pragma omp parallel for schedule(static) if (odd >= kParallelMin)
  for (std::ptrdiff_t k = 0; k < odd; ++k)
    for (int c = 0; c < N; ++c) x[c * stride + even + k] += predict(st[k], x + c * stride);
}

}  // namespace

namespace {

// All levels of analysis (j = J−1 … 0), or synthesis of j = 0 … to_level − 1, on N columns.
template <int N>
void transformGroup(const Icosphere& sphere, const std::vector<std::vector<int32_t>>& update_row,
                    const std::vector<std::vector<double>>& update_weight, bool analysis, int to_level, double* x,
                    std::ptrdiff_t stride) {
  const int level = sphere.level();
  for (int step = 0; step < (analysis ? level : to_level); ++step) {
    const int j = analysis ? level - 1 - step : step;
    const std::ptrdiff_t even = static_cast<std::ptrdiff_t>(Icosphere::vertexCount(j));
    if (analysis)
      forwardLevelOf<N>(sphere.stencils(j), update_row[j].data(), update_weight[j].data(), even, x, stride);
    else
      inverseLevelOf<N>(sphere.stencils(j), update_row[j].data(), update_weight[j].data(), even, x, stride);
  }
}

}  // namespace

void SphericalWavelet::transform(Eigen::MatrixXd& signal, bool analysis, int to_level) const {
  const std::ptrdiff_t stride = signal.rows();
  for (Eigen::Index first = 0; first < signal.cols(); first += kColumnGroup) {
    double* x = signal.col(first).data();
    switch (std::min<Eigen::Index>(kColumnGroup, signal.cols() - first)) {
      case 1: transformGroup<1>(*sphere_, update_row_, update_weight_, analysis, to_level, x, stride); break;
      case 2: transformGroup<2>(*sphere_, update_row_, update_weight_, analysis, to_level, x, stride); break;
      case 3: transformGroup<3>(*sphere_, update_row_, update_weight_, analysis, to_level, x, stride); break;
      default: transformGroup<4>(*sphere_, update_row_, update_weight_, analysis, to_level, x, stride); break;
    }
  }
}

void SphericalWavelet::forward(Eigen::MatrixXd& signal) const {
  assert(static_cast<std::size_t>(signal.rows()) == Icosphere::vertexCount(level_));
  transform(signal, true, 0);
}

void SphericalWavelet::inverse(Eigen::MatrixXd& signal, int to_level) const {
  assert(static_cast<std::size_t>(signal.rows()) == Icosphere::vertexCount(level_));
  assert(to_level >= 0 && to_level <= level_);
  transform(signal, false, to_level);
}

}  // namespace surfelwave
