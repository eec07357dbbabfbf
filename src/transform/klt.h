// Internal: the Karhunen–Loève transform across the channels of a grid signal (Darom et al. 2006
// decorrelate x, y, z, r, g, b before the wavelets; the channels must already share one distortion
// unit, ALGORITHMS.md §0.6). src/transform/klt.cpp.
#pragma once

#include <Eigen/Core>
#include <vector>

namespace surfelwave {

struct Klt {
  Eigen::VectorXd mean;      // C: the (weighted) mean row
  Eigen::MatrixXd basis;     // C × C orthonormal; column t = t-th principal direction, by decreasing variance;
                             // each column's largest-magnitude component is positive (the first one on a tie)
  Eigen::VectorXd variance;  // C: the (weighted) variance along each column of `basis`, decreasing
};

// Fits the KLT to a V × C signal (rows = samples), with optional per-row weights (V entries ≥ 0,
// e.g. vertex areas; empty = uniform). Mean and covariance are the weighted ones (Σ w x / Σ w and
// Σ w (x − mean)(x − mean)ᵀ / Σ w), so integer weights equal repeating rows. Repeated eigenvalues
// (constant channels included) still give an orthonormal basis. With no rows or zero total weight:
// mean 0, identity basis, zero variances. Cost O(V C² + C³); sequential, deterministic.
Klt fitKlt(const Eigen::MatrixXd& signal, const std::vector<double>& row_weights = {});

// y = (x − mean) · basis for every row of the V × C `signal`, in place. Cost O(V C²), OpenMP over rows.
void kltForward(const Klt& klt, Eigen::MatrixXd& signal);
// x = y · basisᵀ + mean for every row, in place: the inverse of kltForward (basis orthonormal).
void kltInverse(const Klt& klt, Eigen::MatrixXd& signal);

}  // namespace surfelwave
