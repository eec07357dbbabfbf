#include "surfelwave/surfel_set.h"

#include <cassert>

namespace surfelwave {

std::size_t scalarTypeSize(ScalarType type) {
  switch (type) {
    case ScalarType::kInt8:
    case ScalarType::kUInt8: return 1;
    case ScalarType::kInt16:
    case ScalarType::kUInt16: return 2;
    case ScalarType::kInt32:
    case ScalarType::kUInt32:
    case ScalarType::kFloat32: return 4;
    case ScalarType::kFloat64: return 8;
  }
  return 0;
}

const char* scalarTypeName(ScalarType type) {
  switch (type) {
    case ScalarType::kInt8: return "char";
    case ScalarType::kUInt8: return "uchar";
    case ScalarType::kInt16: return "short";
    case ScalarType::kUInt16: return "ushort";
    case ScalarType::kInt32: return "int";
    case ScalarType::kUInt32: return "uint";
    case ScalarType::kFloat32: return "float";
    case ScalarType::kFloat64: return "double";
  }
  return "?";
}

const ExtraProperty* SurfelSet::findExtra(const std::string& name) const {
  for (const ExtraProperty& p : extra)
    if (p.name == name) return &p;
  return nullptr;
}

ExtraProperty* SurfelSet::findExtra(const std::string& name) {
  for (ExtraProperty& p : extra)
    if (p.name == name) return &p;
  return nullptr;
}

void SurfelSet::setExtra(ExtraProperty property) {
  assert(property.values.size() == size());
  if (ExtraProperty* existing = findExtra(property.name)) {
    *existing = std::move(property);
  } else {
    extra.push_back(std::move(property));
  }
}

bool SurfelSet::consistent() const {
  const std::size_t n = size();
  auto fits = [n](std::size_t m) { return m == 0 || m == n; };
  if (!fits(normal.size()) || !fits(color.size()) || !fits(radius.size())) return false;
  for (const ExtraProperty& p : extra)
    if (p.values.size() != n) return false;
  return true;
}

BoundingBox boundingBox(const std::vector<Eigen::Vector3d>& points) {
  BoundingBox box;
  if (points.empty()) return box;
  box.min = box.max = points[0];
  for (const Eigen::Vector3d& p : points) {
    box.min = box.min.cwiseMin(p);
    box.max = box.max.cwiseMax(p);
  }
  return box;
}

}  // namespace surfelwave
