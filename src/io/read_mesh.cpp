#include "surfelwave/io.h"

namespace surfelwave {

Result<Mesh> readMesh(const std::string& path, ReadReport* report) {
  const std::string ext = lowerCaseExtension(path);
  if (ext == ".ply") return readPly(path, report);
  if (ext == ".obj") return readObj(path, report);
  if (ext == ".off") return readOff(path, report);
  if (ext == ".pts") return readPts(path, report);
  return Status(ErrorCode::kUnknownFormat,
                path + ": unknown extension '" + ext + "' (supported: .ply .obj .off .pts)");
}

Status validateMesh(const Mesh& mesh) {
  const std::size_t n = mesh.vertices.size();
  if (!mesh.vertices.consistent())
    return Status(ErrorCode::kInvalidArgument, "mesh vertices: attribute arrays do not all have one entry per vertex");
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t)
    for (uint32_t v : mesh.triangles[t])
      if (v >= n)
        return Status(ErrorCode::kIndexOutOfRange, "mesh triangle " + std::to_string(t) + " names vertex " +
                                                       std::to_string(v) + " of " + std::to_string(n));
  if (!mesh.corner_uv.empty()) {
    if (mesh.corner_uv.size() != mesh.triangles.size())
      return Status(ErrorCode::kInvalidArgument, "mesh: corner_uv has " + std::to_string(mesh.corner_uv.size()) +
                                                     " entries for " + std::to_string(mesh.triangles.size()) +
                                                     " triangles");
    for (std::size_t t = 0; t < mesh.corner_uv.size(); ++t)
      for (uint32_t k : mesh.corner_uv[t])
        if (k >= mesh.uv.size())
          return Status(ErrorCode::kIndexOutOfRange, "mesh triangle " + std::to_string(t) +
                                                         " names texture coordinate " + std::to_string(k) + " of " +
                                                         std::to_string(mesh.uv.size()));
  }
  if (!mesh.corner_normal.empty()) {
    if (mesh.corner_normal.size() != mesh.triangles.size())
      return Status(ErrorCode::kInvalidArgument, "mesh: corner_normal has " +
                                                     std::to_string(mesh.corner_normal.size()) + " entries for " +
                                                     std::to_string(mesh.triangles.size()) + " triangles");
    for (std::size_t t = 0; t < mesh.corner_normal.size(); ++t)
      for (uint32_t k : mesh.corner_normal[t])
        if (k >= mesh.corner_normal_pool.size())
          return Status(ErrorCode::kIndexOutOfRange, "mesh triangle " + std::to_string(t) + " names normal " +
                                                         std::to_string(k) + " of " +
                                                         std::to_string(mesh.corner_normal_pool.size()));
  }
  if (mesh.hasTexture() && mesh.texture.rgb.size() != 3 * static_cast<std::size_t>(mesh.texture.width) *
                                                          static_cast<std::size_t>(mesh.texture.height))
    return Status(ErrorCode::kInvalidArgument, "mesh texture: pixel array does not match its size");
  return Status();
}

}  // namespace surfelwave
