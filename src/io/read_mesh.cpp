#include <algorithm>
#include <cctype>
#include <filesystem>

#include "surfelwave/io.h"

namespace surfelwave {

Result<Mesh> readMesh(const std::string& path, ReadReport* report) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  if (ext == ".ply") return readPly(path, report);
  if (ext == ".obj") return readObj(path, report);
  if (ext == ".off") return readOff(path, report);
  if (ext == ".pts") return readPts(path, report);
  return Status(ErrorCode::kUnknownFormat,
                path + ": unknown extension '" + ext + "' (supported: .ply .obj .off .pts)");
}

}  // namespace surfelwave
