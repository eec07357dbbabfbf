#include "prep/analytic_samples.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <numbers>

#include "surfelwave/prep.h"
#include "util/random.h"

namespace surfelwave {
namespace {

constexpr double kPi = std::numbers::pi;

std::vector<Eigen::Vector3d> subdividedOctahedron(int levels) {
  std::vector<Eigen::Vector3d> v = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  std::vector<std::array<uint32_t, 3>> f = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4},
                                            {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
  for (int level = 0; level < levels; ++level) {
    std::map<std::pair<uint32_t, uint32_t>, uint32_t> midpoint;
    auto mid = [&](uint32_t a, uint32_t b) {
      const auto key = std::minmax(a, b);
      auto [it, inserted] = midpoint.try_emplace(key, static_cast<uint32_t>(v.size()));
      if (inserted) v.push_back((v[a] + v[b]).normalized());
      return it->second;
    };
    std::vector<std::array<uint32_t, 3>> next;
    for (const auto& t : f) {
      const uint32_t ab = mid(t[0], t[1]), bc = mid(t[1], t[2]), ca = mid(t[2], t[0]);
      next.push_back({t[0], ab, ca});
      next.push_back({ab, t[1], bc});
      next.push_back({ca, bc, t[2]});
      next.push_back({ab, bc, ca});
    }
    f.swap(next);
  }
  return v;
}

}  // namespace

const char* analyticShapeName(AnalyticShape shape) {
  switch (shape) {
    case AnalyticShape::kPlane: return "plane";
    case AnalyticShape::kSphere: return "sphere";
    case AnalyticShape::kCylinder: return "cylinder";
  }
  return "?";
}

SurfelSet analyticSurfels(AnalyticShape shape, Sampling sampling, uint64_t seed) {
  SurfelSet s;
  const uint64_t stream = mix64(seed ^ 0x416e616c79746963ull);
  uint64_t k = 0;
  auto uniform = [&] { return uniformAt(stream, k++); };
  switch (shape) {
    case AnalyticShape::kPlane:
      for (int i = 0; i < 2500; ++i) {
        const Eigen::Vector3d p = sampling == Sampling::kRegular ? Eigen::Vector3d((i % 50) / 49.0, (i / 50) / 49.0, 0.0)
                                                                 : Eigen::Vector3d(uniform(), uniform(), 0.0);
        s.position.push_back(p);
        s.normal.emplace_back(0, 0, 1);
      }
      break;
    case AnalyticShape::kSphere:
      if (sampling == Sampling::kRegular) {
        s.position = subdividedOctahedron(5);
      } else {
        for (int i = 0; i < 4098; ++i) {
          const double z = 2.0 * uniform() - 1.0, phi = 2.0 * kPi * uniform(), r = std::sqrt(1.0 - z * z);
          s.position.emplace_back(r * std::cos(phi), r * std::sin(phi), z);
        }
      }
      for (const auto& p : s.position) s.normal.push_back(p.normalized());
      break;
    case AnalyticShape::kCylinder:
      for (int i = 0; i < 5002; ++i) {
        const double phi = sampling == Sampling::kRegular ? 2.0 * kPi * (i % 122) / 122.0 : 2.0 * kPi * uniform();
        const double z = sampling == Sampling::kRegular ? -1.0 + 2.0 * (i / 122) / 40.0 : 2.0 * uniform() - 1.0;
        s.position.emplace_back(std::cos(phi), std::sin(phi), z);
        s.normal.emplace_back(std::cos(phi), std::sin(phi), 0.0);
      }
      break;
  }
  (void)estimateRadii(s);
  return s;
}

double analyticGeodesic(AnalyticShape shape, const Eigen::Vector3d& p, const Eigen::Vector3d& q) {
  switch (shape) {
    case AnalyticShape::kPlane: return (p - q).norm();
    case AnalyticShape::kSphere: return std::atan2(p.cross(q).norm(), p.dot(q));
    case AnalyticShape::kCylinder: {
      double dphi = std::abs(std::atan2(p.y(), p.x()) - std::atan2(q.y(), q.x()));
      if (dphi > kPi) dphi = 2.0 * kPi - dphi;
      return std::hypot(dphi, p.z() - q.z());
    }
  }
  return 0.0;
}

}  // namespace surfelwave
