// libFuzzer target: the whole decoder (container, zerotree, inverse transforms, resurfel) on
// arbitrary bytes must return a Status or a surface, never crash, hang or read outside the input.
// Even first byte: the rest is taken as a coefficient stream and wrapped in a valid header (level
// layout, the hole-mask flag and the header version from the second byte), so that the fuzzer reaches
// past the checksums.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <vector>

#include "coding/container.h"
#include "sphere/icosphere.h"
#include "surfelwave/codec.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  std::vector<uint8_t> file;
  if (size >= 2 && (data[0] & 1u) == 0) {  // a real file starts with 0x89, odd
    surfelwave::ContainerHeader header;
    header.surfel_count = 1000;
    header.level = uint8_t(1 + data[1] % 4);
    header.layout = (data[1] & 0x10u) ? (surfelwave::kLayoutGeometry | surfelwave::kLayoutColor)
                                      : surfelwave::kLayoutGeometry;
    if (data[1] & 0x20u) header.flags = surfelwave::kFlagTrimMask;
    if (data[1] & 0x40u) header.major = 1;  // geometry alone in a version-1 header too (else 2.0)
    const int c = header.channels();
    header.klt_mean.assign(std::size_t(c), 0.0f);
    header.klt_basis.assign(std::size_t(c * c), 0);
    for (int k = 0; k < c; ++k) header.klt_basis[std::size_t(k * c + k)] = 16384;
    file = surfelwave::writeContainer(header, data + 2, size - 2);
  } else {
    file.assign(data, data + size);
  }
  // Grids above level 7 run the same code on more vertices, seconds each: the limit refuses them.
  surfelwave::DecompressOptions options;
  options.max_surfels = surfelwave::Icosphere::vertexCount(7);
  surfelwave::Result<surfelwave::DecodedSurface> out = surfelwave::decompress(file.data(), file.size(), options);
  if (out.ok() && out->surfels.size() != out->mesh.vertices.size()) std::abort();
  return 0;
}
