// Analytic test surfaces as latitude/longitude triangle meshes with vertex colours.
#include "surfelwave/generate.h"

#include <cmath>
#include <functional>
#include <numbers>

namespace surfelwave {
namespace {

using Param = std::function<Eigen::Vector3d(double theta, double phi)>;  // theta in [0, pi], phi in [0, 2pi)

Eigen::Vector3f patternColor(double theta, double phi) {
  // Smooth bands in both directions, so that colour coding has structure to find.
  const double a = 0.5 + 0.5 * std::sin(3.0 * phi + 2.0 * std::cos(2.0 * theta));
  const double b = 0.5 + 0.5 * std::cos(5.0 * theta);
  return Eigen::Vector3f(static_cast<float>(0.15 + 0.8 * a), static_cast<float>(0.2 + 0.6 * b),
                         static_cast<float>(0.9 - 0.7 * a * b));
}

// A sphere-like surface: rings of vertices between two pole vertices.
void appendClosedLatLong(Mesh& mesh, int rings, const Param& at) {
  const int segments = 2 * rings;
  const uint32_t base = static_cast<uint32_t>(mesh.vertices.size());
  auto push = [&](double theta, double phi) {
    mesh.vertices.position.push_back(at(theta, phi));
    mesh.vertices.color.push_back(patternColor(theta, phi));
  };
  push(0.0, 0.0);
  for (int i = 1; i < rings; ++i)
    for (int j = 0; j < segments; ++j)
      push(std::numbers::pi * i / rings, 2.0 * std::numbers::pi * j / segments);
  push(std::numbers::pi, 0.0);
  const uint32_t south = static_cast<uint32_t>(mesh.vertices.size()) - 1;
  auto ring = [&](int i, int j) { return base + 1 + static_cast<uint32_t>((i - 1) * segments + (j % segments)); };
  for (int j = 0; j < segments; ++j) mesh.triangles.push_back({base, ring(1, j), ring(1, j + 1)});
  for (int i = 1; i + 1 < rings; ++i)
    for (int j = 0; j < segments; ++j) {
      mesh.triangles.push_back({ring(i, j), ring(i + 1, j), ring(i + 1, j + 1)});
      mesh.triangles.push_back({ring(i, j), ring(i + 1, j + 1), ring(i, j + 1)});
    }
  for (int j = 0; j < segments; ++j) mesh.triangles.push_back({south, ring(rings - 1, j + 1), ring(rings - 1, j)});
}

// A torus-like surface: a periodic grid in both directions.
void appendTorus(Mesh& mesh, int rings, double major, double minor) {
  const int around = 2 * rings;
  const uint32_t base = static_cast<uint32_t>(mesh.vertices.size());
  for (int i = 0; i < rings; ++i)
    for (int j = 0; j < around; ++j) {
      const double v = 2.0 * std::numbers::pi * i / rings, u = 2.0 * std::numbers::pi * j / around;
      mesh.vertices.position.emplace_back((major + minor * std::cos(v)) * std::cos(u),
                                          (major + minor * std::cos(v)) * std::sin(u), minor * std::sin(v));
      mesh.vertices.color.push_back(patternColor(0.5 * v, u));
    }
  auto id = [&](int i, int j) { return base + static_cast<uint32_t>((i % rings) * around + (j % around)); };
  for (int i = 0; i < rings; ++i)
    for (int j = 0; j < around; ++j) {
      mesh.triangles.push_back({id(i, j), id(i, j + 1), id(i + 1, j + 1)});
      mesh.triangles.push_back({id(i, j), id(i + 1, j + 1), id(i + 1, j)});
    }
}

double signedVolume(const Mesh& mesh) {
  double volume = 0.0;
  for (const auto& t : mesh.triangles) {
    const auto& p = mesh.vertices.position;
    volume += p[t[0]].dot(p[t[1]].cross(p[t[2]])) / 6.0;
  }
  return volume;
}

Eigen::Vector3d spherical(double theta, double phi, double r) {
  return r * Eigen::Vector3d(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta));
}

}  // namespace

const std::vector<std::string>& generatedShapeNames() {
  static const std::vector<std::string> names = {"sphere", "ellipsoid", "blob", "torus", "two-spheres"};
  return names;
}

Result<Mesh> generateMesh(const std::string& shape, int resolution) {
  if (resolution < 4 || resolution > 8192)
    return Status(ErrorCode::kInvalidArgument, "generate: resolution must be in [4, 8192], got " + std::to_string(resolution));
  Mesh mesh;
  if (shape == "sphere") {
    appendClosedLatLong(mesh, resolution, [](double t, double p) { return spherical(t, p, 1.0); });
  } else if (shape == "ellipsoid") {
    appendClosedLatLong(mesh, resolution, [](double t, double p) {
      return Eigen::Vector3d(spherical(t, p, 1.0).cwiseProduct(Eigen::Vector3d(1.0, 0.7, 0.5)));
    });
  } else if (shape == "blob") {
    appendClosedLatLong(mesh, resolution, [](double t, double p) {
      const double r = 1.0 + 0.18 * std::sin(3.0 * t) * std::cos(2.0 * p) + 0.08 * std::cos(5.0 * p) * std::sin(t);
      return spherical(t, p, r);
    });
  } else if (shape == "torus") {
    appendTorus(mesh, resolution, 1.0, 0.35);
  } else if (shape == "two-spheres") {
    appendClosedLatLong(mesh, resolution, [](double t, double p) { return spherical(t, p, 1.0); });
    appendClosedLatLong(mesh, resolution, [](double t, double p) {
      return Eigen::Vector3d(spherical(t, p, 1.0) + Eigen::Vector3d(3.0, 0.0, 0.0));
    });
  } else {
    std::string known;
    for (const std::string& n : generatedShapeNames()) known += (known.empty() ? "" : ", ") + n;
    return Status(ErrorCode::kInvalidArgument, "generate: unknown shape '" + shape + "' (known: " + known + ")");
  }
  if (signedVolume(mesh) < 0.0)
    for (auto& t : mesh.triangles) std::swap(t[1], t[2]);
  return mesh;
}

}  // namespace surfelwave
