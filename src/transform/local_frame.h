// Internal: geometry wavelet coefficients in local frames (Khodakovsky, Schröder & Sweldens,
// "Progressive Geometry Compression", 2000; ALGORITHMS.md §10.1). A wavelet coefficient of the
// x, y, z channels is a 3-D displacement of an odd vertex from its butterfly prediction; only its
// component along the surface normal changes the shape. Each is expressed as (normal, tangent,
// tangent) in a frame taken from the coarser level's surface, which the decoder has too, so the
// tangential parts can be given fewer bits (tangentialWeight).
#pragma once

#include <Eigen/Core>

#include "transform/spherical_wavelet.h"

namespace surfelwave {

// coefficients: the V_J × C output of wavelet.forward with x, y, z in columns 0..2. The frame of
// the odd vertex on level-j edge (a, b) comes from the level-j scaling coefficients λ_j (the
// coarse surface): normal = the sum of the normals of the two level-j triangles on the edge,
// first tangent = the edge direction made normal-orthogonal. The 12 base rows stay in x, y, z.
// Encoder (exact coarse levels) and decoder (decoded coarse levels) compute the frames the same
// way; their frames differ only by the decoder's coarse error, which changes a decoded
// coefficient's direction by a second-order amount. Cost: J partial inverse transforms, O(V_J).
void geometryToLocalFrames(const SphericalWavelet& wavelet, Eigen::MatrixXd& coefficients);
void geometryFromLocalFrames(const SphericalWavelet& wavelet, Eigen::MatrixXd& coefficients);

// The coding weight of the two tangential components of wavelet band j (rows [V_j, V_{j+1})) of a
// level-J transform, relative to the normal component; 0 drops them.
double tangentialWeight(int band, int level);

}  // namespace surfelwave
