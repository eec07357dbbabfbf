#include "transform/local_frame.h"

#include <Eigen/Geometry>
#include <cmath>
#include <cstddef>

namespace surfelwave {
namespace {

constexpr std::ptrdiff_t kParallelMin = 1 << 15;  // odd vertices of one band

// Rows n, t1, t2 of the frame of `stencil` on the coarse positions (rows of `coarse`); the
// identity where the coarse surface is degenerate there.
Eigen::Matrix3d frameOf(const OddVertexStencil& stencil, const Eigen::MatrixXd& coarse) {
  const Eigen::Vector3d a = coarse.row(stencil.v0).transpose(), b = coarse.row(stencil.v1).transpose();
  const Eigen::Vector3d f0 = coarse.row(stencil.f0).transpose(), f1 = coarse.row(stencil.f1).transpose();
  const Eigen::Vector3d edge = b - a;
  const Eigen::Vector3d normal = edge.cross(f0 - a) + (a - b).cross(f1 - b);
  const double normal_length = normal.norm();
  if (!(normal_length > 0.0) || !std::isfinite(normal_length)) return Eigen::Matrix3d::Identity();
  const Eigen::Vector3d n = normal / normal_length;
  const Eigen::Vector3d along = edge - edge.dot(n) * n;
  const double along_length = along.norm();
  if (!(along_length > 1e-9 * edge.norm()) || !std::isfinite(along_length)) return Eigen::Matrix3d::Identity();
  const Eigen::Vector3d t1 = along / along_length;
  Eigen::Matrix3d frame;
  frame.row(0) = n.transpose();
  frame.row(1) = t1.transpose();
  frame.row(2) = n.cross(t1).transpose();
  return frame;
}

// Rotates the geometry rows of band j with the frames of λ_j held in `coarse`.
void rotateBand(const Icosphere& sphere, int j, const Eigen::MatrixXd& coarse, bool to_local,
                Eigen::MatrixXd& coefficients) {
  const auto stencils = sphere.stencils(j);
  const auto first = std::ptrdiff_t(Icosphere::vertexCount(j));
  const auto count = std::ptrdiff_t(stencils.size());
#pragma omp parallel for schedule(static) if (count >= kParallelMin)
  for (std::ptrdiff_t e = 0; e < count; ++e) {
    const Eigen::Matrix3d frame = frameOf(stencils[std::size_t(e)], coarse);
    const Eigen::Vector3d d = coefficients.block<1, 3>(first + e, 0).transpose();
    const Eigen::Vector3d rotated = to_local ? Eigen::Vector3d(frame * d) : Eigen::Vector3d(frame.transpose() * d);
    coefficients.block<1, 3>(first + e, 0) = rotated.transpose();
  }
}

}  // namespace

void geometryToLocalFrames(const SphericalWavelet& wavelet, Eigen::MatrixXd& coefficients) {
  const int level = wavelet.level();
  Eigen::MatrixXd coarse = Eigen::MatrixXd::Zero(coefficients.rows(), 3);
  // Finest band first: λ_j depends only on rows < V_j, which are still in x, y, z.
  for (int j = level - 1; j >= 0; --j) {
    const auto rows = Eigen::Index(Icosphere::vertexCount(j));
    coarse.topRows(rows) = coefficients.block(0, 0, rows, 3);
    wavelet.inverse(coarse, j);
    rotateBand(wavelet.sphere(), j, coarse, true, coefficients);
  }
}

void geometryFromLocalFrames(const SphericalWavelet& wavelet, Eigen::MatrixXd& coefficients) {
  const int level = wavelet.level();
  Eigen::MatrixXd coarse = Eigen::MatrixXd::Zero(coefficients.rows(), 3);
  // Coarsest band first: λ_j needs the bands below j back in x, y, z.
  for (int j = 0; j < level; ++j) {
    const auto rows = Eigen::Index(Icosphere::vertexCount(j));
    coarse.topRows(rows) = coefficients.block(0, 0, rows, 3);
    wavelet.inverse(coarse, j);
    rotateBand(wavelet.sphere(), j, coarse, false, coefficients);
  }
}

// Measured on max-planck, the lion and a generated blob (ALGORITHMS.md §10.8 suggested dropping
// the finest two bands' tangents): 1/2 and 1/4 on the finest two bands was within 0.4 dB of the
// best of {1, 1/2, 1/4, 1/8, 0} pairs everywhere, while 0 caps D2 at high rates (66.5 dB instead
// of 73.4 on max-planck at 4 bpp) and 1 (a pure rotation) gains nothing over x, y, z.
double tangentialWeight(int band, int level) { return band >= level - 2 ? 0.25 : 0.5; }

}  // namespace surfelwave
