// The codec tests' input: a bumpy coloured genus-0 surface, small enough that the whole codec
// runs in a second.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "coding/container.h"
#include "surfelwave/generate.h"
#include "surfelwave/prep.h"

namespace surfelwave {

// A whole file's header flags and size (any format version).
inline uint8_t headerFlags(const std::vector<uint8_t>& file) {
  Result<ContainerView> view = readContainer(file.data(), file.size());
  EXPECT_TRUE(view.ok());
  return view.ok() ? view->header.flags : 0;
}
inline std::size_t headerSize(const std::vector<uint8_t>& file) {
  Result<ContainerView> view = readContainer(file.data(), file.size());
  EXPECT_TRUE(view.ok());
  return view.ok() ? view->header_size : 0;
}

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

// The blob's radial projection with a cap crushed towards the north pole: `cap` radians of the
// surface (3/4 by default) on 1/20 of that of the sphere, so the grid's edges span the cap.
inline std::vector<Eigen::Vector3d> crushedCapMap(const SurfelSet& surfels, double cap = 0.75) {
  const double kCap = cap;
  constexpr double kCrush = 0.05;
  std::vector<Eigen::Vector3d> sphere(surfels.size());
  for (std::size_t i = 0; i < surfels.size(); ++i) {
    const Eigen::Vector3d u = surfels.position[i].normalized();
    const double theta = std::acos(std::clamp(u.z(), -1.0, 1.0)), phi = std::atan2(u.y(), u.x());
    const double crushed = theta < kCap ? kCrush * theta
                                        : kCrush * kCap + (theta - kCap) * (M_PI - kCrush * kCap) / (M_PI - kCap);
    sphere[i] = Eigen::Vector3d(std::sin(crushed) * std::cos(phi), std::sin(crushed) * std::sin(phi), std::cos(crushed));
  }
  return sphere;
}

}  // namespace surfelwave
