// Internal: scattered-data interpolation by the Franke–Nielson modified quadratic Shepard method
// (ALGORITHMS.md §3.1), on the unit sphere (§3.2: resampling the surfel signal onto the grid) and,
// for testing the definition, in the plane. Both run the same core (src/sphere/resample.cpp).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <vector>

#include "surfelwave/status.h"

namespace surfelwave {

struct ResampleOptions {
  int nodal_neighbours = 13;   // NQ: nodes in each nodal quadratic's least-squares fit (≥ 5)
  int weight_neighbours = 19;  // NW: R_k is the distance to node k's NW-th nearest other node (Renka's local radius, ≥ 1)
  // > 0: columns 0..2 of the values are 3-D positions, and a node only enters a fit or a sum when
  // its position lies within geometry_gate × (the anchor's distance to its 6th nearest node in
  // 3-D) of the anchor's (the fitted node; the target's nearest node). A map that crushes a
  // thin part puts distant parts of the surface side by side on the sphere; this keeps them apart.
  double geometry_gate = 0.0;
};

struct ResampleReport {
  std::size_t targets = 0;
  std::size_t fallback_targets = 0;       // targets outside every R_k, evaluated with the coverage fallback of §3.2
  std::size_t ill_conditioned_nodes = 0;  // nodal fits whose quadratic (or, if degenerate, all) terms were damped
  std::size_t coincident_nodes = 0;       // nodes within 1e-12 of a lower-indexed node (left out of the others' fits)
  double ms = 0.0;
};

// Interpolates a C-channel signal given at N scattered unit vectors at M unit vectors.
//   nodes   N unit vectors (|x| = 1 within 1e-6), values N × C, targets M unit vectors; returns M × C.
// F(v) = Σ_k W_k(v) Q_k(v) / Σ_k W_k(v) with the chord distance d_k = |v − y_k|, Shepard weights
// W_k = [(R_k − d_k)_+ / (R_k d_k)]², and nodal quadratics Q_k in the gnomonic chart at y_k, fitted
// once per node by weighted least squares to its NQ nearest nodes (one factorisation for all C
// channels). A target within 1e-12 of a node returns that node's values (the lowest-indexed one
// when several coincide). A target outside every R_k uses the coverage fallback: its NW nearest
// nodes with the common radius 1.1 × the distance to the NW-th (counted in the report).
// Channels are independent: column c of the result depends only on column c of `values`, bit for
// bit. The result does not depend on the thread count.
// Errors (kInvalidArgument): fewer than NQ + 1 nodes (or distinct nodes), values.rows() ≠ N,
// C = 0, options out of range, a non-unit or non-finite node or target, a non-finite value.
// Cost: O(N log N) to build the search trees, O(N (NQ + NW) log N) for the fits,
// O(M (log N + NW) C) for the evaluation; memory about 6·C + 18 doubles per node. OpenMP over nodes
// and over targets.
Result<Eigen::MatrixXd> resampleOnSphere(const std::vector<Eigen::Vector3d>& nodes, const Eigen::MatrixXd& values,
                                         const std::vector<Eigen::Vector3d>& targets,
                                         const ResampleOptions& options = {}, ResampleReport* report = nullptr);

// The same method in the plane (§3.1 as written): Euclidean distances and (u, v) = x − x_k.
//   nodes N points, values N × C, targets M points; returns M × C. Same errors (bar the unit
// check) and cost as resampleOnSphere. It reproduces quadratic polynomials exactly wherever no
// nodal fit needed damping.
Result<Eigen::MatrixXd> frankeNielsonPlanar(const std::vector<Eigen::Vector2d>& nodes, const Eigen::MatrixXd& values,
                                            const std::vector<Eigen::Vector2d>& targets,
                                            const ResampleOptions& options = {}, ResampleReport* report = nullptr);

}  // namespace surfelwave
