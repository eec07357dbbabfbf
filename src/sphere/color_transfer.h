// Internal: the colour of the input surfels carried onto reconstructed surface points, as the
// MPEG point-cloud coders recolour their decoded geometry before coding attributes. A point that
// is the nearest of some input surfels takes their mean colour; every other point takes the colour
// of its nearest input surfel. This serves both directions of the nearest-neighbour colour
// metrics (ALGORITHMS.md §7), where an interpolated colour between two patches matches neither.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace surfelwave {

// Colours (0..1) for `targets` from the surfels at `positions` with `colors`. Targets with
// active[t] = 0 (e.g. trimmed away) are never the nearest of a surfel (if active is empty, all
// are active) but still get their nearest surfel's colour. Deterministic for any thread count.
// Cost: two k-d trees and one 1-NN query per surfel and per target, parallel.
std::vector<Eigen::Vector3d> transferColors(const std::vector<Eigen::Vector3d>& positions,
                                            const std::vector<Eigen::Vector3f>& colors,
                                            const std::vector<Eigen::Vector3d>& targets,
                                            const std::vector<uint8_t>& active = {});

}  // namespace surfelwave
