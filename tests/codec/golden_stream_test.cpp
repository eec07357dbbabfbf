// Frozen .sfw files must keep decoding to the same surface: the hashes change only with a format
// version. 1.0: `surfelwave compress` of a generated ellipsoid at 400 bytes. 1.1: a generated blob
// (`generate blob --count 3000 --seed 3`, 2,501 surfels with z below 80 % of its height), at 600 bytes: hole mask and local frames.
// 1.2: `surfelwave compress` of `generate blob --count 3000 --seed 3` at 900 bytes: colour in its own
// stream (share 0.6, chosen automatically), local frames.
// 1.6: the 1.1 input's kind (`generate blob --count 3000 --seed 3 --resolution 64`, the 2,491
// surfels below 80 % of its height) with a map whose south cap is crushed (the codec tests'
// crushedCapMap about −z), `--bytes 3000 --sphere MAP --color-share 0.4 --level-offset 0
// --area-warp 0 --color-level-offset 1`: hole mask, a deferred snap mask of 589 flags, split
// colour on a finer grid, every mask modelled with its same-level neighbours.
// 2.0 (the compact header): `generate blob --count 3000 --seed 3`, `compress --bytes 400 --no-color`
// (level 4, local frames) and `compress --bytes 900` (split colour, share and levels automatic).
#include <gtest/gtest.h>

#include <cstring>

#include "surfelwave/codec.h"
#include "surfelwave/io.h"

namespace surfelwave {
namespace {

uint64_t fnv1a(const void* data, std::size_t size, uint64_t h = 1469598103934665603ull) {
  const auto* p = static_cast<const uint8_t*>(data);
  for (std::size_t i = 0; i < size; ++i) h = (h ^ p[i]) * 1099511628211ull;
  return h;
}

// Positions rounded to float, colours to 8 bits: what a PLY of the result holds.
uint64_t surfaceHash(const DecodedSurface* out) {
  uint64_t h = fnv1a(nullptr, 0);
  for (std::size_t i = 0; i < out->surfels.size(); ++i) {
    const Eigen::Vector3f p = out->surfels.position[i].cast<float>();
    h = fnv1a(p.data(), sizeof(float) * 3, h);
    if (!out->surfels.hasColors()) continue;
    uint8_t rgb[3];
    for (int k = 0; k < 3; ++k) rgb[k] = uint8_t(std::lround(out->surfels.color[i][k] * 255.0f));
    h = fnv1a(rgb, 3, h);
  }
  return h;
}

Result<DecodedSurface> decodeFile(const std::string& name, std::size_t size, DecompressReport* report) {
  Result<std::string> bytes = readFile(std::string(SURFELWAVE_TEST_DATA) + "/" + name);
  if (!bytes.ok()) return bytes.status();
  EXPECT_EQ(bytes->size(), size);
  const int major = name[std::string("golden-v").size()] - '0', minor = name[std::string("golden-v1.").size()] - '0';
  EXPECT_EQ(uint8_t((*bytes)[4]), major);
  EXPECT_EQ(uint8_t((*bytes)[5]), minor);
  return decompress(reinterpret_cast<const uint8_t*>(bytes->data()), bytes->size(), {}, report);
}

// What one frozen file decodes to. −1: not checked.
struct Golden {
  const char* name;  // also the gtest name
  const char* file;
  std::size_t bytes;
  int coded_level, level;
  std::size_t grid_vertices;  // decoded surfels plus trimmed ones
  bool color;
  long geometry_stream_bytes, color_stream_bytes, snapped_vertices, trimmed_vertices;  // −2: some (> 0)
  uint64_t hash;
};

const Golden kGolden[] = {
    {"Version1", "golden-v1.0-ellipsoid-color-400.sfw", 400, 4, 4, 2562, true, -1, -1, -1, 0, 0xab8edfc3079588bdull},
    {"Version1_1WithHoleMaskAndLocalFrames", "golden-v1.1-open-blob-color-600.sfw", 600, 4, 4, 2562, true, -1, -1, -1,
     -2, 0x91e4771abcd6941bull},
    {"Version1_2WithSplitColour", "golden-v1.2-blob-split-color-900.sfw", 900, 5, 5, 10242, true, 300, 445, -1, 0,
     0xf70675743605da9eull},
    {"Version1_6WithHoleAndSnapMasks", "golden-v1.6-open-blob-snap-3000.sfw", 3000, 4, 5, 10242, true, -1, -1, 589, 233,
     0x402261a57840464dull},
    {"Version2_0Geometry", "golden-v2.0-blob-geometry-400.sfw", 400, 4, 4, 2562, false, -1, -1, -1, 0,
     0x6d747e565e9d8c48ull},
    {"Version2_0WithSplitColour", "golden-v2.0-blob-split-color-900.sfw", 900, 5, 5, 10242, true, 332, 493, -1, 0,
     0xe6873c20d0d1400aull},
};

void PrintTo(const Golden& golden, std::ostream* out) { *out << golden.file; }

class GoldenStream : public testing::TestWithParam<Golden> {};

TEST_P(GoldenStream, DecodesToTheFrozenSurface) {
  const Golden& g = GetParam();
  DecompressReport report;
  Result<DecodedSurface> out = decodeFile(g.file, g.bytes, &report);
  ASSERT_TRUE(out.ok()) << out.status().toString();
  EXPECT_EQ(report.coded_level, g.coded_level);
  EXPECT_EQ(report.level, g.level);
  EXPECT_EQ(out->surfels.size() + report.trimmed_vertices, g.grid_vertices);
  EXPECT_EQ(out->surfels.hasColors(), g.color);
  auto expect = [](long want, std::size_t got, const char* what) {
    if (want == -2) EXPECT_GT(got, 0u) << what;
    else if (want >= 0) EXPECT_EQ(got, std::size_t(want)) << what;
  };
  expect(g.geometry_stream_bytes, report.geometry_stream_bytes, "geometry stream bytes");
  expect(g.color_stream_bytes, report.color_stream_bytes, "colour stream bytes");
  expect(g.snapped_vertices, report.snapped_vertices, "snapped vertices");
  expect(g.trimmed_vertices, report.trimmed_vertices, "trimmed vertices");
  EXPECT_EQ(surfaceHash(&*out), g.hash);
}

INSTANTIATE_TEST_SUITE_P(Frozen, GoldenStream, testing::ValuesIn(kGolden),
                         [](const testing::TestParamInfo<Golden>& info) { return std::string(info.param.name); });

}  // namespace
}  // namespace surfelwave
