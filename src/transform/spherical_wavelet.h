// Internal: Schröder–Sweldens spherical wavelets on the icosahedral hierarchy — the lifted
// butterfly in the vertex basis (ALGORITHMS.md §1.2–1.3), with the level weights of §2.6.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <vector>

#include "sphere/icosphere.h"

namespace surfelwave {

// The transform tables of one icosphere level J (stencils, per-level integrals, update weights,
// basis norms), built once and shared by encoder and decoder. Signals are V_J × C column-major
// matrices with rows in the nested vertex order; channels are transformed independently.
class SphericalWavelet {
 public:
  // Cost O(V_J) for the tables plus J + 1 single-channel inverse transforms for the basis norms.
  // Memory about 45 bytes per finest vertex on top of the icosphere (0.47 GB at level 10).
  explicit SphericalWavelet(std::shared_ptr<const Icosphere> sphere);
  // The shared tables of `level` (0..Icosphere::kMaxLevel), built once on first use, on the shared
  // Icosphere::get(level). Thread-safe (one mutex per level).
  static std::shared_ptr<const SphericalWavelet> get(int level);

  int level() const { return level_; }
  const Icosphere& sphere() const { return *sphere_; }

  // Analysis, in place on a V_J × C signal: afterwards rows < V_0 hold the base scaling
  // coefficients λ_{0,·} and rows [V_j, V_{j+1}) the level-j wavelet coefficients γ_{j,·}.
  // Cost O(V_J · C); no allocation.
  void forward(Eigen::MatrixXd& signal) const;
  // Synthesis, in place; undoes forward up to rounding (≈ 1e-15 relative).
  void inverse(Eigen::MatrixXd& signal) const { inverse(signal, level_); }
  // Synthesis of levels 0 .. to_level − 1 only (0 <= to_level <= J): afterwards rows < V_to_level
  // hold the level-to_level scaling coefficients λ_{to_level,·} (the coarse signal, interpolated
  // at the level-to_level vertices when all finer coefficients are zero); rows ≥ V_to_level keep
  // their wavelet coefficients. Cost O(V_to_level · C).
  void inverse(Eigen::MatrixXd& signal, int to_level) const;

  // I_{j,k} = ∫ φ_{j,k} over the unit sphere, V_j entries (0 <= j <= J); they sum to 4π. The
  // finest level has one third of the spherical area of the triangles around each vertex.
  const std::vector<double>& integrals(int j) const;
  // ‖ψ‖ per row (§2.6), V_J entries: the discrete area-weighted L2 norm sqrt(Σ_k I_{J,k} f_k²) of
  // the synthesised basis function of the row's coefficient — one value per band (base scaling
  // functions, then each wavelet level), measured on one generic function of the band (base
  // vertex 0; the level-j odd vertex nearest the centre of level-0 triangle 0).
  const std::vector<double>& basisNorms() const { return basis_norms_; }

 private:
  // Analysis of all levels, or synthesis of levels 0 .. to_level − 1.
  void transform(Eigen::MatrixXd& signal, bool analysis, int to_level) const;

  std::shared_ptr<const Icosphere> sphere_;
  int level_;
  std::vector<std::vector<double>> integrals_;       // J + 1 levels
  // Update gather lists, per level j < J: for even vertex v < V_j, the odd rows V_j + k of its
  // level-j edges (ascending) and s_{j,v,m} = I_{j+1,m} / (2 I_{j,v}); 5 entries for a base
  // vertex, 6 for any other, so vertex v's list starts at 5v (v < 12) or 60 + 6(v − 12).
  std::vector<std::vector<int32_t>> update_row_;
  std::vector<std::vector<double>> update_weight_;
  std::vector<double> basis_norms_;
};

}  // namespace surfelwave
