// Compresses a generated sphere to 600 bytes and decodes it, through the installed headers and
// library only. Exit code 0 when the round trip works.
#include <cstdio>
#include <string>
#include <vector>

#include "surfelwave/codec.h"
#include "surfelwave/generate.h"
#include "surfelwave/prep.h"

namespace sw = surfelwave;

int fail(const std::string& message) {
  std::fprintf(stderr, "consumer: %s\n", message.c_str());
  return 1;
}

int main() {
  constexpr std::size_t kSurfels = 800, kBudget = 600;
  sw::Result<sw::Mesh> mesh = sw::generateMesh("sphere", 32);
  if (!mesh.ok()) return fail(mesh.status().toString());
  sw::Result<sw::SurfelSet> surfels = sw::surfelize(*mesh, {.count = kSurfels});
  if (!surfels.ok()) return fail(surfels.status().toString());

  sw::CompressOptions options;
  options.bytes = kBudget;
  options.level_offset = 0;  // the first grid level with more vertices than surfels
  sw::Result<std::vector<uint8_t>> file = sw::compress(*surfels, options);
  if (!file.ok()) return fail(file.status().toString());
  if (file->empty() || file->size() > kBudget) return fail(std::to_string(file->size()) + " bytes for a budget of 600");

  sw::DecompressReport report;
  sw::Result<sw::DecodedSurface> decoded = sw::decompress(file->data(), file->size(), {}, &report);
  if (!decoded.ok()) return fail(decoded.status().toString());
  // The grid has more vertices than the input has surfels, and a sphere has no holes to trim.
  if (report.surfels_in != kSurfels || decoded->surfels.size() <= kSurfels)
    return fail("the header says " + std::to_string(report.surfels_in) + " input surfels; decoded " +
                std::to_string(decoded->surfels.size()));
  std::printf("consumer: %zu surfels -> %zu bytes -> %zu surfels\n", kSurfels, file->size(), decoded->surfels.size());
  return 0;
}
