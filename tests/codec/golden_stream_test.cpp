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

#include <algorithm>
#include <cstring>

#include "surfelwave/codec.h"
#include "surfelwave/io.h"
#include "util/crc32.h"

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

std::string goldenBytes(const std::string& name) {
  Result<std::string> bytes = readFile(std::string(SURFELWAVE_TEST_DATA) + "/" + name);
  EXPECT_TRUE(bytes.ok()) << bytes.status().toString();
  return bytes.ok() ? *bytes : std::string();
}

Result<DecodedSurface> decodeBytes(const std::string& bytes, const DecompressOptions& options = {},
                                   DecompressReport* report = nullptr) {
  return decompress(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size(), options, report);
}

Result<DecodedSurface> decodeFile(const std::string& name, std::size_t size, DecompressReport* report) {
  const std::string bytes = goldenBytes(name);
  EXPECT_EQ(bytes.size(), size);
  if (bytes.size() < 6) return Status(ErrorCode::kFileRead, name);
  const int major = name[std::string("golden-v").size()] - '0', minor = name[std::string("golden-v1.").size()] - '0';
  EXPECT_EQ(uint8_t(bytes[4]), major);
  EXPECT_EQ(uint8_t(bytes[5]), minor);
  return decodeBytes(bytes, {}, report);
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

// The surfel limit refuses each grid before it is built, names it, and lets a grid of exactly
// the limit through.
TEST(GoldenStreamLimit, EveryGridIsHeldToTheSurfelLimit) {
  const std::string geometry = goldenBytes("golden-v2.0-blob-geometry-400.sfw");  // level 4: 2,562 vertices
  DecompressOptions options;
  options.max_surfels = 2562;
  Result<DecodedSurface> at_limit = decodeBytes(geometry, options);
  ASSERT_TRUE(at_limit.ok()) << at_limit.status().toString();
  const auto frozen = std::find_if(std::begin(kGolden), std::end(kGolden), [](const Golden& g) {
    return std::string(g.file) == "golden-v2.0-blob-geometry-400.sfw";
  });
  ASSERT_NE(frozen, std::end(kGolden));
  EXPECT_EQ(surfaceHash(&*at_limit), frozen->hash);
  auto refused = [](const Result<DecodedSurface>& out, const std::string& what) {
    ASSERT_FALSE(out.ok());
    EXPECT_EQ(out.status().code(), ErrorCode::kCountTooLarge);
    EXPECT_NE(out.status().message().find(what), std::string::npos) << out.status().message();
  };
  options.max_surfels = 2561;
  refused(decodeBytes(geometry, options), "the coded grid (level 4) has 2562 vertices, over the limit of 2561");
  options.max_surfels = 2562;
  options.level = 5;
  refused(decodeBytes(geometry, options), "the output grid (level 5) has 10242 vertices");
  // Coded on level 4, colour on level 5; put out on level 4.
  options.level = 4;
  refused(decodeBytes(goldenBytes("golden-v1.6-open-blob-snap-3000.sfw"), options), "the colour grid (level 5)");
  // A header rewritten to level 10 (its checksum mended) is refused on the header alone.
  std::string level10 = geometry;
  const std::size_t header_size = uint8_t(level10[6]);
  level10[7] = 10;
  const uint32_t crc = crc32(reinterpret_cast<const uint8_t*>(level10.data()), header_size - 4);
  for (int k = 0; k < 4; ++k) level10[header_size - 4 + std::size_t(k)] = char((crc >> (8 * k)) & 0xFF);
  options = {};
  options.max_surfels = 1000000;
  refused(decodeBytes(level10, options), "the coded grid (level 10) has 10485762 vertices");
}

}  // namespace
}  // namespace surfelwave
