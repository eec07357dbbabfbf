// libFuzzer target: the PLY reader on arbitrary bytes must return a Status or a consistent Mesh,
// never crash, hang or touch memory outside the input.
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "surfelwave/io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  surfelwave::ReadReport report;
  surfelwave::Result<surfelwave::Mesh> mesh = surfelwave::readPlyFromMemory("fuzz.ply", data, size, &report);
  if (!mesh.ok()) {
    if (mesh.status().message().rfind("fuzz.ply: ", 0) != 0) std::abort();
    return 0;
  }
  const surfelwave::Mesh& m = *mesh;
  if (!m.vertices.consistent() || report.triangles != m.triangles.size()) std::abort();
  for (const auto& t : m.triangles)
    for (uint32_t v : t)
      if (v >= m.vertices.size()) std::abort();
  return 0;
}
