// Mesh vertices to surfels. Normals: OBJ corner normals (mean over the vertex's corners), else
// area-weighted face normals (the sum of the unnormalised cross products). Radius: longest
// incident edge / sqrt(3), so that the discs cover every triangle whose largest angle is at most
// 120 degrees. Colour: vertex colour, else the mean bilinear texture colour over the corners.
// Departure: when the file gave per-vertex normals (e.g. PLY nx ny nz) and no corner normals,
// those are kept (normalised) rather than recomputed from the faces.
#include <algorithm>
#include <cmath>
#include <string>

#include "surfelwave/prep.h"

namespace surfelwave {
namespace {

constexpr uint32_t kDropped = 0xFFFFFFFFu;


}  // namespace

Result<SurfelSet> meshToSurfels(const Mesh& mesh, ReadReport* report) {
  if (Status s = validateMesh(mesh); !s.ok()) return s;
  if (!mesh.hasFaces()) {
    if (report) report->unreferenced_dropped = 0;
    return mesh.vertices;
  }
  const SurfelSet& in = mesh.vertices;
  const std::size_t n = in.size();

  std::vector<uint32_t> new_index(n, kDropped);
  for (const auto& tri : mesh.triangles)
    for (uint32_t v : tri) new_index[v] = 0;
  std::size_t kept = 0;
  for (std::size_t v = 0; v < n; ++v)
    if (new_index[v] != kDropped) new_index[v] = static_cast<uint32_t>(kept++);
  if (report) report->unreferenced_dropped = n - kept;

  SurfelSet out;
  out.position.resize(kept);
  for (std::size_t v = 0; v < n; ++v)
    if (new_index[v] != kDropped) out.position[new_index[v]] = in.position[v];

  // Normals, longest incident edges and corner colours, accumulated per kept vertex.
  const bool corner_normals = !mesh.corner_normal.empty();
  const bool file_normals = !corner_normals && in.hasNormals();
  const bool vertex_colors = in.hasColors();
  const bool texture_colors = !vertex_colors && mesh.hasTexture();
  std::vector<Eigen::Vector3d> normal_sum(kept, Eigen::Vector3d::Zero());
  std::vector<Eigen::Vector3d> face_sum(kept, Eigen::Vector3d::Zero());
  std::vector<double> longest2(kept, 0.0);
  std::vector<Eigen::Vector3d> color_sum(texture_colors ? kept : 0, Eigen::Vector3d::Zero());
  std::vector<uint32_t> corners(texture_colors ? kept : 0, 0);

  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& tri = mesh.triangles[t];
    const Eigen::Vector3d& a = in.position[tri[0]];
    const Eigen::Vector3d& b = in.position[tri[1]];
    const Eigen::Vector3d& c = in.position[tri[2]];
    const Eigen::Vector3d face = (b - a).cross(c - a);
    const double e2[3] = {(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()};
    for (int k = 0; k < 3; ++k) {
      const uint32_t v = new_index[tri[k]];
      face_sum[v] += face;
      // Corner k touches edges k (k → k+1) and k+2 (k+2 → k).
      longest2[v] = std::max({longest2[v], e2[k], e2[(k + 2) % 3]});
      if (corner_normals) normal_sum[v] += mesh.corner_normal_pool[mesh.corner_normal[t][k]];
      if (texture_colors) {
        const Eigen::Vector2d& uv = mesh.uv[mesh.corner_uv[t][k]];
        color_sum[v] += sampleTexture(mesh.texture, uv.x(), uv.y()).cast<double>();
        ++corners[v];
      }
    }
  }

  out.normal.resize(kept);
  std::size_t undefined_normals = 0;
  for (std::size_t v = 0; v < n; ++v) {
    if (new_index[v] == kDropped) continue;
    const uint32_t i = new_index[v];
    Eigen::Vector3d chosen = corner_normals ? normal_sum[i] : (file_normals ? in.normal[v] : face_sum[i]);
    if (!(chosen.norm() > 0.0) || !std::isfinite(chosen.norm())) chosen = face_sum[i];
    if (!(chosen.norm() > 0.0) || !std::isfinite(chosen.norm())) {
      chosen = Eigen::Vector3d::UnitZ();
      ++undefined_normals;
    }
    out.normal[i] = chosen.normalized();
  }
  if (undefined_normals > 0 && report)
    report->warnings.push_back(std::to_string(undefined_normals) +
                               " vertices touch only degenerate triangles; their normal was set to +z");

  out.radius.resize(kept);
  const double sqrt3 = std::sqrt(3.0);
  for (std::size_t i = 0; i < kept; ++i) out.radius[i] = std::sqrt(longest2[i]) / sqrt3;

  if (vertex_colors) {
    out.color.resize(kept);
    for (std::size_t v = 0; v < n; ++v)
      if (new_index[v] != kDropped) out.color[new_index[v]] = in.color[v];
  } else if (texture_colors) {
    out.color.resize(kept);
    for (std::size_t i = 0; i < kept; ++i) out.color[i] = (color_sum[i] / corners[i]).cast<float>();
  }

  for (const ExtraProperty& p : in.extra) {
    ExtraProperty q;
    q.name = p.name;
    q.type = p.type;
    q.values.resize(kept);
    for (std::size_t v = 0; v < n; ++v)
      if (new_index[v] != kDropped) q.values[new_index[v]] = p.values[v];
    out.extra.push_back(std::move(q));
  }
  return out;
}

}  // namespace surfelwave
