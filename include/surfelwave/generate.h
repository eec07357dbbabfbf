// Analytic test surfaces, so that the demo and the tests run without any downloaded model.
#pragma once

#include <string>
#include <vector>

#include "surfelwave/io.h"
#include "surfelwave/status.h"

namespace surfelwave {

// Names accepted by generateMesh: "sphere" (unit radius), "ellipsoid" (semi-axes 1, 0.7, 0.5),
// "blob" (a bumpy genus-0 surface), "torus" (R = 1, r = 0.35; genus 1), "two-spheres" (two
// disjoint unit spheres, 3 apart along x). Every shape carries a smooth colour pattern as
// vertex colours.
const std::vector<std::string>& generatedShapeNames();

// A closed, consistently outward-oriented triangle mesh of the named shape. `resolution` is the
// number of latitude rings (longitude segments are twice that); cost O(resolution²).
Result<Mesh> generateMesh(const std::string& shape, int resolution = 128);

}  // namespace surfelwave
