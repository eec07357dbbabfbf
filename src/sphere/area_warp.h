// Internal: a fold-free warp of the sphere that evens out how much surface each part of the
// sphere carries, applied by the encoder between the map and the resampling (beyond the paper).
//
// The stress map crushes thin parts (ears, limbs, horns): there the grid puts a few vertices on a
// lot of surface, and the decoded surface loses exactly that detail. The warp moves the mapped
// points with the velocity -∇ log ρ of their area density ρ, the density-equalising flow of
// Gastner & Newman's diffusion cartograms (PNAS 2004), under which ρ diffuses with unit
// diffusivity: run for the time `length`², it evens out the density over distances up to about
// `length` radians and leaves the larger-scale layout of the map alone. It runs on the icosphere
// grid of `grid_level` (spacing h): per step the points' area (their radius², splatted with
// barycentric weights) becomes a density per vertex, smoothed by one implicit diffusion step
// (M + s² L) ρ' = M ρ (lumped mass, cotangent Laplacian), and every grid vertex moves by
// -dt ∇ log ρ'. A point moves with the piecewise-linear interpolation of its triangle's vertices,
// so each step is a piecewise-linear homeomorphism of the sphere when no grid triangle turns over;
// dt is at most `max_step` / (the fastest vertex's speed) and is halved until every moved triangle
// keeps 0.8 to 1.25 times its signed area. The holes of an open surface (vertices whose density
// is below 5 % of the uniform one) are given the mean density of the rest and do not move, so the
// flow pulls the surface over them less (not never: tests/codec/codec_test.cpp). The README
// (Compression) gives the measured effect on the shared models.
// The map the encoder needs is only its own: the decoder never sees it.
#pragma once

#include <Eigen/Core>
#include <vector>

namespace surfelwave {

struct AreaWarpOptions {
  double length = 0.1;  // radians; 0: no warp
  // The flow's grid; -1: the finest of levels 1..5 with at most N / 2 vertices (N points), so
  // that a vertex's density rests on a few points. Its spacing h = sqrt(4π / V) sets the rest.
  int grid_level = -1;
  int max_steps = 100;
  double max_step = 0.18;  // in h: how far a grid vertex may move per step
  double smoothing = 1.4;  // s in h: the density's smoothing length
};

struct AreaWarpReport {
  int steps = 0;
  int halvings = 0;               // step halvings to keep every grid triangle positive
  double density_spread_before = 0.0;  // log10 of the 90th over the 10th percentile of the smoothed density
  double density_spread_after = 0.0;   // (per grid vertex, weighted by vertex area)
};

// Moves the unit vectors `sphere` (one per surfel, weight `area` each, ≥ 0, not all 0) in place.
// Deterministic whatever the thread count. Cost per step O(N) to move the points (a point that
// leaves its triangle is located again in O(grid_level)) plus O(V) for the grid
// (V = 10·4^grid_level + 2), after one sparse factorisation of size V per process.
void warpToEvenArea(const std::vector<double>& area, std::vector<Eigen::Vector3d>& sphere,
                    const AreaWarpOptions& options = {}, AreaWarpReport* report = nullptr);

}  // namespace surfelwave
