// Compresses a model (argv[1], else a generated one) at 2 bits per surfel; decodes a prefix, then all of it.
#include <cstdio>

#include "surfelwave/codec.h"
#include "surfelwave/generate.h"
#include "surfelwave/metrics.h"
#include "surfelwave/prep.h"

namespace sw = surfelwave;
int fail(const sw::Status& status) { std::fprintf(stderr, "%s\n", status.toString().c_str()); return 1; }

int main(int argc, char** argv) {
  sw::Result<sw::SurfelSet> surfels =
      argc > 1 ? sw::loadSurfels(argv[1]) : sw::surfelize(*sw::generateMesh("blob", 64), {.count = 3000});
  if (!surfels.ok()) return fail(surfels.status());
  sw::CompressOptions options;
  options.bits_per_surfel = 2.0;
  sw::CompressReport report;
  sw::Result<std::vector<uint8_t>> stream = sw::compress(*surfels, options, &report);
  if (!stream.ok()) return fail(stream.status());
  for (std::size_t bytes : {report.header_bytes + (stream->size() - report.header_bytes) / 4, stream->size()}) {
    sw::Result<sw::DecodedSurface> decoded = sw::decompress(stream->data(), stream->size(), {.max_bytes = bytes});
    if (!decoded.ok()) return fail(decoded.status());
    sw::Result<sw::MlsError> mls = sw::mlsError(*surfels, decoded->surfels);
    sw::Result<sw::PointMetrics> points = sw::pointMetrics(*surfels, decoded->surfels);
    if (!mls.ok() || !points.ok()) return fail(mls.ok() ? points.status() : mls.status());
    std::printf("%6zu bytes: %5zu surfels, E_RMS %.5f d_bb, D2 PSNR %.2f dB\n", bytes, decoded->surfels.size(),
                mls->e_rms, points->d2_psnr);
  }
}
