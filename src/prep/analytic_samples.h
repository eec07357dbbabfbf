// Internal: the analytic surfaces of the paper's Table 1 (plane, sphere, cylinder), sampled
// regularly as the paper describes or uniformly at random by area, with exact geodesics.
#pragma once

#include <cstdint>

#include "surfelwave/surfel_set.h"

namespace surfelwave {

enum class AnalyticShape { kPlane, kSphere, kCylinder };
enum class Sampling { kRegular, kRandom };

const char* analyticShapeName(AnalyticShape shape);

// Plane: the unit square z = 0, 2,500 surfels (a 50 × 50 grid when regular). Sphere: the unit
// sphere, 4,098 surfels (the octahedron subdivided five times and projected when regular).
// Cylinder: radius 1, height 2 (diameter = height), open, 5,002 surfels (122 equiangular
// around × 41 equidistant along the axis when regular). Exact unit normals; radii by
// estimateRadii's default rule.
SurfelSet analyticSurfels(AnalyticShape shape, Sampling sampling, uint64_t seed = 1);

// The exact geodesic distance between two points of the shape.
double analyticGeodesic(AnalyticShape shape, const Eigen::Vector3d& p, const Eigen::Vector3d& q);

}  // namespace surfelwave
