// The Karhunen–Loève transform across channels (principal components of the C × C channel
// covariance, Eigen's SelfAdjointEigenSolver), as Darom et al. 2006 apply it to the 6-channel grid
// signal before the wavelet transform. Departures: optional per-row weights (vertex areas make the
// statistics those of the surface rather than of the grid's sampling), and a deterministic sign
// per basis vector so that encoder and decoder agree on it from the same data.
#include "transform/klt.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstddef>

namespace surfelwave {

Klt fitKlt(const Eigen::MatrixXd& signal, const std::vector<double>& row_weights) {
  const Eigen::Index rows = signal.rows(), channels = signal.cols();
  assert(row_weights.empty() || static_cast<Eigen::Index>(row_weights.size()) == rows);
  auto weight = [&](Eigen::Index r) { return row_weights.empty() ? 1.0 : row_weights[static_cast<std::size_t>(r)]; };

  Klt klt;
  klt.mean = Eigen::VectorXd::Zero(channels);
  klt.basis = Eigen::MatrixXd::Identity(channels, channels);
  klt.variance = Eigen::VectorXd::Zero(channels);

  double total = 0.0;
  for (Eigen::Index r = 0; r < rows; ++r) {
    assert(weight(r) >= 0.0 && std::isfinite(weight(r)));
    total += weight(r);
  }
  if (channels == 0 || !(total > 0.0)) return klt;

  // Two passes (mean, then centred products) for accuracy; rows in order for determinism.
  for (Eigen::Index r = 0; r < rows; ++r) {
    const double w = weight(r);
    if (w == 0.0) continue;
    for (Eigen::Index c = 0; c < channels; ++c) klt.mean[c] += w * signal(r, c);
  }
  klt.mean /= total;
  Eigen::MatrixXd covariance = Eigen::MatrixXd::Zero(channels, channels);
  Eigen::VectorXd centred(channels);
  for (Eigen::Index r = 0; r < rows; ++r) {
    const double w = weight(r);
    if (w == 0.0) continue;
    for (Eigen::Index c = 0; c < channels; ++c) centred[c] = signal(r, c) - klt.mean[c];
    for (Eigen::Index a = 0; a < channels; ++a)
      for (Eigen::Index b = a; b < channels; ++b) covariance(a, b) += w * centred[a] * centred[b];
  }
  for (Eigen::Index a = 0; a < channels; ++a)
    for (Eigen::Index b = a; b < channels; ++b) covariance(b, a) = covariance(a, b) /= total;

  // Eigenvalues come in increasing order: reverse them.
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(covariance);
  for (Eigen::Index t = 0; t < channels; ++t) {
    const Eigen::Index source = channels - 1 - t;
    klt.variance[t] = std::max(0.0, solver.eigenvalues()[source]);
    Eigen::VectorXd column = solver.eigenvectors().col(source);
    // Sign: the largest-magnitude component positive; near-ties (within rounding) go to the first.
    const double largest = column.cwiseAbs().maxCoeff();
    Eigen::Index pick = 0;
    while (std::abs(column[pick]) < largest * (1.0 - 1e-12)) ++pick;
    if (column[pick] < 0.0) column = -column;
    klt.basis.col(t) = column;
  }
  return klt;
}

void kltForward(const Klt& klt, Eigen::MatrixXd& signal) {
  const Eigen::Index rows = signal.rows(), channels = signal.cols();
  assert(klt.mean.size() == channels && klt.basis.rows() == channels && klt.basis.cols() == channels);
#pragma omp parallel
  {
    Eigen::VectorXd centred(channels);
#pragma omp for schedule(static)
    for (Eigen::Index r = 0; r < rows; ++r) {
      for (Eigen::Index c = 0; c < channels; ++c) centred[c] = signal(r, c) - klt.mean[c];
      for (Eigen::Index t = 0; t < channels; ++t) {
        double y = 0.0;
        for (Eigen::Index c = 0; c < channels; ++c) y += centred[c] * klt.basis(c, t);
        signal(r, t) = y;
      }
    }
  }
}

void kltInverse(const Klt& klt, Eigen::MatrixXd& signal) {
  const Eigen::Index rows = signal.rows(), channels = signal.cols();
  assert(klt.mean.size() == channels && klt.basis.rows() == channels && klt.basis.cols() == channels);
#pragma omp parallel
  {
    Eigen::VectorXd coefficients(channels);
#pragma omp for schedule(static)
    for (Eigen::Index r = 0; r < rows; ++r) {
      for (Eigen::Index t = 0; t < channels; ++t) coefficients[t] = signal(r, t);
      for (Eigen::Index c = 0; c < channels; ++c) {
        double x = 0.0;
        for (Eigen::Index t = 0; t < channels; ++t) x += coefficients[t] * klt.basis(c, t);
        signal(r, c) = x + klt.mean[c];
      }
    }
  }
}

}  // namespace surfelwave
