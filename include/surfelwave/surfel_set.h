// SurfelSet: the data every stage reads and writes.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace surfelwave {

// The on-disk scalar type of a property, kept so that extra properties round-trip exactly.
enum class ScalarType : uint8_t { kInt8, kUInt8, kInt16, kUInt16, kInt32, kUInt32, kFloat32, kFloat64 };

// Size in bytes and PLY name ("char", "uchar", ..., "double") of a scalar type.
std::size_t scalarTypeSize(ScalarType type);
const char* scalarTypeName(ScalarType type);

// A named per-surfel scalar that the library does not interpret but carries through
// (e.g. "confidence", "intensity", "geodesic"). values.size() == SurfelSet::size().
// Values are held as double, which represents every supported on-disk type exactly.
struct ExtraProperty {
  std::string name;
  ScalarType type = ScalarType::kFloat32;
  std::vector<double> values;
};

// Structure of arrays, one entry per surfel. An attribute is present exactly when its
// vector is non-empty; then it has size() entries. Nothing is guessed from zeros.
struct SurfelSet {
  std::vector<Eigen::Vector3d> position;  // N, input units
  std::vector<Eigen::Vector3d> normal;    // N or 0; unit length
  std::vector<Eigen::Vector3f> color;     // N or 0; linear RGB in [0, 1] (8-bit on disk)
  std::vector<double> radius;             // N or 0; input units
  std::vector<ExtraProperty> extra;       // each with N values

  std::size_t size() const { return position.size(); }
  bool empty() const { return position.empty(); }
  bool hasNormals() const { return !normal.empty(); }
  bool hasColors() const { return !color.empty(); }
  bool hasRadii() const { return !radius.empty(); }

  // nullptr when absent.
  const ExtraProperty* findExtra(const std::string& name) const;
  ExtraProperty* findExtra(const std::string& name);
  // Adds (or replaces) an extra property; values.size() must equal size().
  void setExtra(ExtraProperty property);

  // True when every present attribute has size() entries.
  bool consistent() const;
};

// Axis-aligned bounding box of the positions; both corners are 0 for an empty set.
struct BoundingBox {
  Eigen::Vector3d min = Eigen::Vector3d::Zero();
  Eigen::Vector3d max = Eigen::Vector3d::Zero();
  double diagonal() const { return (max - min).norm(); }
};
BoundingBox boundingBox(const std::vector<Eigen::Vector3d>& points);

}  // namespace surfelwave
