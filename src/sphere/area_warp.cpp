#include "sphere/area_warp.h"

#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <utility>

#include "sphere/icosphere.h"

namespace surfelwave {
namespace {

using Triangles = std::vector<std::array<int32_t, 3>>;

// Grid vertices whose smoothed density is below this (of the uniform one) lie in a hole of an
// open surface or next to one. They are given the mean density of the rest (and smoothed again)
// and do not move, so that a hole neither pulls the surface over itself nor sets the step length.
constexpr double kEmptyDensity = 0.05;

// A step may shrink or grow a grid triangle by at most this factor; the flow's steps compose, and
// steps that each distort little keep the composite smooth at the scale of the points.
constexpr double kLeastAreaRatio = 0.8;

// The flow follows −∇ log ρ with ρ clamped below at this (of the uniform density), so that the
// pull of an almost empty vertex stays bounded.
constexpr double kDensityFloor = 1e-3;

// The signed volume u · (b × c) of the corners' cone: positive when u is on the inner side of
// the great circle through b and c.
double side(const Eigen::Vector3d& u, const Eigen::Vector3d& b, const Eigen::Vector3d& c) { return u.dot(b.cross(c)); }

// The grid triangle of `level` that holds u, found by descending the subdivision from the 20
// base triangles (child 4t + c of triangle t), with its barycentric weights (gnomonic: of the
// point where the ray through u meets the flat triangle). At every level the child whose
// smallest weight is largest is taken, so a point on an edge still gets one triangle.
struct Location {
  int32_t triangle;
  Eigen::Vector3d weight;
};

Eigen::Vector3d coneWeights(const std::vector<Eigen::Vector3d>& v, const std::array<int32_t, 3>& t,
                            const Eigen::Vector3d& u) {
  const Eigen::Vector3d &a = v[std::size_t(t[0])], &b = v[std::size_t(t[1])], &c = v[std::size_t(t[2])];
  return Eigen::Vector3d(side(u, b, c), side(u, c, a), side(u, a, b));
}

Location locate(const Icosphere& grid, int level, const Eigen::Vector3d& u) {
  const std::vector<Eigen::Vector3d>& v = grid.vertices();
  auto weights = [&](const std::array<int32_t, 3>& t) { return coneWeights(v, t, u); };
  int32_t best = 0;
  Eigen::Vector3d best_w;
  double best_min = -1e300;
  for (int32_t t = 0; t < 20; ++t) {
    const Eigen::Vector3d w = weights(grid.triangles(0)[std::size_t(t)]);
    if (w.minCoeff() > best_min) {
      best_min = w.minCoeff();
      best = t;
      best_w = w;
    }
  }
  for (int j = 1; j <= level; ++j) {
    const Triangles& triangles = grid.triangles(j);
    const int32_t parent = best;
    best_min = -1e300;
    for (int32_t c = 0; c < 4; ++c) {
      const int32_t t = 4 * parent + c;
      const Eigen::Vector3d w = weights(triangles[std::size_t(t)]);
      if (w.minCoeff() > best_min) {
        best_min = w.minCoeff();
        best = t;
        best_w = w;
      }
    }
  }
  best_w = best_w.cwiseMax(0.0);
  return {best, best_w / best_w.sum()};
}

// As above, trying `guess` (the point's triangle before it moved) first: the same answer.
Location locate(const Icosphere& grid, int level, const Eigen::Vector3d& u, int32_t guess) {
  const Eigen::Vector3d w = coneWeights(grid.vertices(), grid.triangles(level)[std::size_t(guess)], u);
  if (w.minCoeff() > 0.0) return {guess, w / w.sum()};
  return locate(grid, level, u);
}

// What the flow needs of the grid, for one level and smoothing length: built once per process.
struct WarpGrid {
  Eigen::VectorXd vertex_area;                               // lumped mass (a third of each flat triangle)
  std::vector<std::array<Eigen::Vector3d, 3>> hat_gradient;  // per triangle, ∇ of each corner's hat function
  std::vector<double> triangle_area, signed_volume;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> smoother;  // M + s² L
};

const WarpGrid& warpGrid(int level, double smoothing) {
  static std::mutex mutex;
  static std::map<std::pair<int, double>, std::unique_ptr<WarpGrid>> cache;
  const std::lock_guard<std::mutex> lock(mutex);
  std::unique_ptr<WarpGrid>& slot = cache[{level, smoothing}];
  if (slot) return *slot;
  slot = std::make_unique<WarpGrid>();
  WarpGrid& g = *slot;
  const std::shared_ptr<const Icosphere> grid = Icosphere::get(level);
  const std::vector<Eigen::Vector3d>& vertices = grid->vertices();
  const Triangles& triangles = grid->triangles(level);
  const Eigen::Index nv = Eigen::Index(vertices.size());
  const std::size_t nt = triangles.size();
  g.vertex_area = Eigen::VectorXd::Zero(nv);
  g.hat_gradient.resize(nt);
  g.triangle_area.resize(nt);
  g.signed_volume.resize(nt);
  std::vector<Eigen::Triplet<double>> entries;
  entries.reserve(nt * 12 + std::size_t(nv));
  const double s2 = smoothing * smoothing;
  for (std::size_t t = 0; t < nt; ++t) {
    const std::array<int32_t, 3>& tri = triangles[t];
    const Eigen::Vector3d &a = vertices[std::size_t(tri[0])], &b = vertices[std::size_t(tri[1])],
                          &c = vertices[std::size_t(tri[2])];
    const Eigen::Vector3d normal = (b - a).cross(c - a);
    const double twice_area = normal.norm();
    g.triangle_area[t] = 0.5 * twice_area;
    g.signed_volume[t] = a.dot(b.cross(c));
    const Eigen::Vector3d unit = normal / twice_area;
    g.hat_gradient[t] = {unit.cross(c - b) / twice_area, unit.cross(a - c) / twice_area, unit.cross(b - a) / twice_area};
    for (int k = 0; k < 3; ++k) {
      g.vertex_area[tri[std::size_t(k)]] += g.triangle_area[t] / 3.0;
      const int32_t i0 = tri[std::size_t(k)], i1 = tri[std::size_t((k + 1) % 3)], i2 = tri[std::size_t((k + 2) % 3)];
      const Eigen::Vector3d e1 = vertices[std::size_t(i1)] - vertices[std::size_t(i0)];
      const Eigen::Vector3d e2 = vertices[std::size_t(i2)] - vertices[std::size_t(i0)];
      const double w = s2 * 0.5 * e1.dot(e2) / e1.cross(e2).norm();  // s² × half the cotangent at i0
      entries.emplace_back(i1, i2, -w);
      entries.emplace_back(i2, i1, -w);
      entries.emplace_back(i1, i1, w);
      entries.emplace_back(i2, i2, w);
    }
  }
  for (Eigen::Index v = 0; v < nv; ++v) entries.emplace_back(v, v, g.vertex_area[v]);
  Eigen::SparseMatrix<double> system(nv, nv);
  system.setFromTriplets(entries.begin(), entries.end());
  g.smoother.compute(system);
  return g;
}

// Log10 of the ratio of the area-weighted 90th to 10th percentile of a per-vertex density.
double spread(const Eigen::VectorXd& density, const Eigen::VectorXd& vertex_area) {
  std::vector<std::pair<double, double>> sorted(std::size_t(density.size()));
  for (Eigen::Index v = 0; v < density.size(); ++v) sorted[std::size_t(v)] = {density[v], vertex_area[v]};
  std::sort(sorted.begin(), sorted.end());
  const double total = vertex_area.sum();
  double below = 0.0, p10 = sorted.front().first, p90 = sorted.back().first;
  bool have10 = false, have90 = false;
  for (const auto& [value, weight] : sorted) {
    below += weight;
    if (!have10 && below >= 0.1 * total) p10 = value, have10 = true;
    if (!have90 && below >= 0.9 * total) p90 = value, have90 = true;
  }
  return std::log10(std::max(p90, 1e-12) / std::max(p10, 1e-12));
}

}  // namespace

void warpToEvenArea(const std::vector<double>& area, std::vector<Eigen::Vector3d>& sphere,
                    const AreaWarpOptions& options, AreaWarpReport* report) {
  AreaWarpReport local;
  AreaWarpReport& r = report ? *report : local;
  r = AreaWarpReport{};
  double total_area = 0.0;
  for (double a : area) total_area += a;
  if (!(options.length > 0.0) || options.max_steps <= 0 || sphere.empty() || !(total_area > 0.0)) return;

  int level = options.grid_level;
  if (level < 0) {
    level = 1;
    while (level < 5 && Icosphere::vertexCount(level + 1) <= sphere.size() / 2) ++level;
  }
  const double spacing = std::sqrt(4.0 * M_PI / double(Icosphere::vertexCount(level)));
  const std::shared_ptr<const Icosphere> grid = Icosphere::get(level);
  const std::vector<Eigen::Vector3d>& vertices = grid->vertices();
  const Triangles& triangles = grid->triangles(level);
  const Eigen::Index nv = Eigen::Index(vertices.size());
  const std::size_t nt = triangles.size();

  const WarpGrid& g = warpGrid(level, options.smoothing * spacing);
  const Eigen::VectorXd& vertex_area = g.vertex_area;

  const std::size_t n = sphere.size();
  std::vector<Location> where(n);
  Eigen::VectorXd mass(nv), density(nv), log_density(nv), used_area = Eigen::VectorXd::Zero(nv);
  for (std::size_t t = 0; t < nt; ++t)  // each vertex's velocity is the mean over its triangles
    for (int k = 0; k < 3; ++k) used_area[triangles[t][std::size_t(k)]] += g.triangle_area[t];
  std::vector<uint8_t> empty(vertices.size());
  std::vector<Eigen::Vector3d> velocity(vertices.size()), moved(vertices.size());
#pragma omp parallel for schedule(static)
  for (std::size_t i = 0; i < n; ++i) where[i] = locate(*grid, level, sphere[i]);
  auto smoothedDensity = [&]() {
    mass.setZero();
    for (std::size_t i = 0; i < n; ++i) {  // in point order: the sums do not depend on threads
      const std::array<int32_t, 3>& tri = triangles[std::size_t(where[i].triangle)];
      for (int k = 0; k < 3; ++k) mass[tri[std::size_t(k)]] += area[i] * where[i].weight[k];
    }
    const double to_uniform = 4.0 * M_PI / total_area;  // a uniform spread has density 1
    mass *= to_uniform;
    density = g.smoother.solve(mass);  // M ρ with ρ = mass / vertex area
    double covered_mass = 0.0, covered_area = 0.0;
    for (Eigen::Index v = 0; v < nv; ++v) {
      empty[std::size_t(v)] = density[v] < kEmptyDensity;
      if (!empty[std::size_t(v)]) covered_mass += density[v] * vertex_area[v], covered_area += vertex_area[v];
    }
    if (covered_area < vertex_area.sum() && covered_area > 0.0) {
      const double mean = covered_mass / covered_area;
      for (Eigen::Index v = 0; v < nv; ++v)
        if (empty[std::size_t(v)]) mass[v] += mean * vertex_area[v];
      density = g.smoother.solve(mass);
    }
  };

  smoothedDensity();
  r.density_spread_before = spread(density, vertex_area);
  double remaining = options.length * options.length;  // flow time: ρ diffuses with unit diffusivity
  while (remaining > 0.0 && r.steps < options.max_steps) {
    for (Eigen::Index v = 0; v < nv; ++v) log_density[v] = std::log(std::max(density[v], kDensityFloor));
    std::fill(velocity.begin(), velocity.end(), Eigen::Vector3d::Zero());
    for (std::size_t t = 0; t < nt; ++t) {
      const std::array<int32_t, 3>& tri = triangles[t];
      const Eigen::Vector3d grad = log_density[tri[0]] * g.hat_gradient[t][0] +
                                   log_density[tri[1]] * g.hat_gradient[t][1] +
                                   log_density[tri[2]] * g.hat_gradient[t][2];
      for (int k = 0; k < 3; ++k) velocity[std::size_t(tri[std::size_t(k)])] -= g.triangle_area[t] * grad;
    }
    double fastest = 0.0;
    for (Eigen::Index v = 0; v < nv; ++v) {
      Eigen::Vector3d& w = velocity[std::size_t(v)];
      if (empty[std::size_t(v)] || !(used_area[v] > 0.0)) {
        w.setZero();
        continue;
      }
      const Eigen::Vector3d& x = vertices[std::size_t(v)];
      w /= used_area[v];
      w -= w.dot(x) * x;
      fastest = std::max(fastest, w.norm());
    }
    if (!(fastest > 0.0)) break;
    double dt = std::min(remaining, options.max_step * spacing / fastest);
    bool positive = false;
    for (int tries = 0; tries < 30 && !positive; ++tries) {
      for (Eigen::Index v = 0; v < nv; ++v)
        moved[std::size_t(v)] = (vertices[std::size_t(v)] + dt * velocity[std::size_t(v)]).normalized();
      positive = true;
      for (std::size_t t = 0; t < nt && positive; ++t) {
        const std::array<int32_t, 3>& tri = triangles[t];
        const double volume = moved[std::size_t(tri[0])].dot(moved[std::size_t(tri[1])].cross(moved[std::size_t(tri[2])]));
        positive = volume >= kLeastAreaRatio * g.signed_volume[t] && volume <= g.signed_volume[t] / kLeastAreaRatio;
      }
      if (!positive) {
        dt *= 0.5;
        ++r.halvings;
      }
    }
    if (!positive) break;
    remaining -= dt;
#pragma omp parallel for schedule(static)
    for (std::size_t i = 0; i < n; ++i) {
      const std::array<int32_t, 3>& tri = triangles[std::size_t(where[i].triangle)];
      const Eigen::Vector3d& w = where[i].weight;
      sphere[i] = (w[0] * moved[std::size_t(tri[0])] + w[1] * moved[std::size_t(tri[1])] +
                   w[2] * moved[std::size_t(tri[2])]).normalized();
      where[i] = locate(*grid, level, sphere[i], where[i].triangle);
    }
    ++r.steps;
    smoothedDensity();
  }
  r.density_spread_after = spread(density, vertex_area);
}

}  // namespace surfelwave
