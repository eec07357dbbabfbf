// Test helper: a generated analytic shape (generateMesh at resolution 64) surfelized to `count`
// surfels.
#pragma once

#include <gtest/gtest.h>

#include <string>

#include "surfelwave/generate.h"
#include "surfelwave/prep.h"

namespace surfelwave {

inline SurfelSet surfelizedShape(const std::string& shape, std::size_t count) {
  Result<Mesh> mesh = generateMesh(shape, 64);
  EXPECT_TRUE(mesh.ok()) << shape;
  if (!mesh.ok()) return {};
  SurfelizeOptions options;
  options.count = count;
  Result<SurfelSet> surfels = surfelize(*mesh, options);
  EXPECT_TRUE(surfels.ok()) << shape;
  return surfels.ok() ? *surfels : SurfelSet{};
}

}  // namespace surfelwave
