#include "transform/local_frame.h"

#include <gtest/gtest.h>

#include <cmath>

namespace surfelwave {
namespace {

// An ellipsoid with bumps, sampled at the grid vertices: a smooth closed surface.
Eigen::MatrixXd bumpyEllipsoid(const Icosphere& grid) {
  const auto& v = grid.vertices();
  Eigen::MatrixXd x(Eigen::Index(v.size()), 3);
  for (std::size_t i = 0; i < v.size(); ++i) {
    const Eigen::Vector3d& u = v[i];
    const double r = 1.0 + 0.1 * std::sin(3.0 * u.x()) * std::cos(2.0 * u.y());
    x.row(Eigen::Index(i)) << 1.0 * r * u.x(), 0.7 * r * u.y(), 0.5 * r * u.z();
  }
  return x;
}

TEST(LocalFrames, RoundTripIsExactAndKeepsTheBaseRows) {
  const auto wavelet = SphericalWavelet::get(5);
  Eigen::MatrixXd c = bumpyEllipsoid(wavelet->sphere());
  wavelet->forward(c);
  Eigen::MatrixXd local = c;
  geometryToLocalFrames(*wavelet, local);
  EXPECT_EQ(local.topRows(12), c.topRows(12));
  // A rotation per row: every detail keeps its length.
  for (Eigen::Index i = 0; i < c.rows(); ++i) EXPECT_NEAR(local.row(i).norm(), c.row(i).norm(), 1e-12);
  Eigen::MatrixXd back = local;
  geometryFromLocalFrames(*wavelet, back);
  EXPECT_LT((back - c).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(LocalFrames, SeparateTheGridsTangentialOffsetFromTheNormalDetail) {
  const auto wavelet = SphericalWavelet::get(6);
  Eigen::MatrixXd c = bumpyEllipsoid(wavelet->sphere());
  wavelet->forward(c);
  geometryToLocalFrames(*wavelet, c);
  const auto first = Eigen::Index(Icosphere::vertexCount(5));
  const Eigen::MatrixXd finest = c.bottomRows(c.rows() - first);
  // On the geodesic-midpoint grid the butterfly leaves an O(h) tangential offset, while the normal
  // part of a smooth surface's detail is O(h²): in good frames the normal column holds a tiny
  // share of the energy (measured 1/1500 here; frames that missed the normal would leave it about
  // a third, as x, y, z do).
  const double normal = finest.col(0).squaredNorm(), tangential = finest.rightCols(2).squaredNorm();
  EXPECT_LT(normal, tangential / 100.0);
  Eigen::MatrixXd xyz = bumpyEllipsoid(wavelet->sphere());
  wavelet->forward(xyz);
  const Eigen::MatrixXd finest_xyz = xyz.bottomRows(c.rows() - first);
  for (int k = 0; k < 3; ++k) EXPECT_GT(finest_xyz.col(k).squaredNorm(), tangential / 100.0);
}

}  // namespace
}  // namespace surfelwave
