// Internal: moves each resampled grid vertex onto the least-squares plane of the input surfels it
// stands for (beyond the paper), applied by the encoder between the resampling and the transform.
//
// The decoded surface has one point per grid vertex, and that point stands for every input surfel
// nearer to it than to any other vertex: its cell. The paper's MLS error and pc_error's D2 both
// measure along normals, so what counts is how far the cell's surfels lie from the vertex along
// the cell's normal. Resampling puts the vertex on the surface, where a curved cell's surfels lie
// to one side of it: on a convex patch of radius R and curvature κ all of them below the vertex, by
// κR²/4 on average. Moving the vertex along the cell's mean normal by the mean offset of its
// surfels puts it on their least-squares plane; on the bunny at 0.57 bpp this raised D2 from 61.10
// to 61.79 dB with E_RMS lower too (docs/compression.md). Only the encoder changes: the decoder
// decodes what it is given.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <vector>

namespace surfelwave {

struct CellFitReport {
  std::size_t moved = 0;  // vertices moved: those whose cell holds a surfel and has a mean normal
  double rms_shift = 0.0;  // over the moved vertices, in input units
};

// `position`, `normal`: the input surfels (unit normals); `vertex`: the grid vertices' positions,
// moved in place. A vertex whose cell is empty, or whose surfels face so many ways that their mean
// normal is shorter than kLeastMeanNormal (both sides of a thin sheet), stays where it is.
// Deterministic whatever the thread count; O(N log V).
void fitVerticesToCells(const std::vector<Eigen::Vector3d>& position, const std::vector<Eigen::Vector3d>& normal,
                        std::vector<Eigen::Vector3d>& vertex, CellFitReport* report = nullptr);

}  // namespace surfelwave
