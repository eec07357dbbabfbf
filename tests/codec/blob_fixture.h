// The codec tests' input: a bumpy coloured genus-0 surface, small enough that the whole codec
// runs in a second.
#pragma once

#include <gtest/gtest.h>

#include "surfelwave/generate.h"
#include "surfelwave/prep.h"

namespace surfelwave {

inline const SurfelSet& blob() {
  static const SurfelSet surfels = [] {
    Result<Mesh> mesh = generateMesh("blob", 64);
    EXPECT_TRUE(mesh.ok());
    SurfelizeOptions options;
    options.count = 3000;
    options.seed = 3;
    Result<SurfelSet> s = surfelize(*mesh, options);
    EXPECT_TRUE(s.ok());
    return *s;
  }();
  return surfels;
}

}  // namespace surfelwave
