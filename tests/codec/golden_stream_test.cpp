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

TEST(GoldenStream, Version1DecodesToTheFrozenSurface) {
  DecompressReport report;
  Result<DecodedSurface> out = decodeFile("golden-v1.0-ellipsoid-color-400.sfw", 400, &report);
  ASSERT_TRUE(out.ok()) << out.status().toString();
  EXPECT_EQ(report.coded_level, 4);
  EXPECT_EQ(out->surfels.size(), 2562u);
  ASSERT_TRUE(out->surfels.hasColors());
  EXPECT_EQ(surfaceHash(&*out), 0xab8edfc3079588bdull);
}

TEST(GoldenStream, Version1_1WithHoleMaskAndLocalFramesDecodesToTheFrozenSurface) {
  DecompressReport report;
  Result<DecodedSurface> out = decodeFile("golden-v1.1-open-blob-color-600.sfw", 600, &report);
  ASSERT_TRUE(out.ok()) << out.status().toString();
  EXPECT_EQ(report.coded_level, 4);
  EXPECT_GT(report.trimmed_vertices, 0u);
  EXPECT_EQ(out->surfels.size() + report.trimmed_vertices, 2562u);
  ASSERT_TRUE(out->surfels.hasColors());
  EXPECT_EQ(surfaceHash(&*out), 0x91e4771abcd6941bull);
}

TEST(GoldenStream, Version1_2WithSplitColourDecodesToTheFrozenSurface) {
  DecompressReport report;
  Result<DecodedSurface> out = decodeFile("golden-v1.2-blob-split-color-900.sfw", 900, &report);
  ASSERT_TRUE(out.ok()) << out.status().toString();
  EXPECT_EQ(report.coded_level, 5);
  EXPECT_EQ(report.geometry_stream_bytes, 300u);
  EXPECT_EQ(report.color_stream_bytes, 445u);
  EXPECT_EQ(out->surfels.size(), 10242u);
  ASSERT_TRUE(out->surfels.hasColors());
  EXPECT_EQ(surfaceHash(&*out), 0xf70675743605da9eull);
}

TEST(GoldenStream, Version1_6WithHoleAndSnapMasksDecodesToTheFrozenSurface) {
  DecompressReport report;
  Result<DecodedSurface> out = decodeFile("golden-v1.6-open-blob-snap-3000.sfw", 3000, &report);
  ASSERT_TRUE(out.ok()) << out.status().toString();
  EXPECT_EQ(report.coded_level, 4);
  EXPECT_EQ(report.level, 5);
  EXPECT_EQ(report.snapped_vertices, 589u);
  EXPECT_EQ(report.trimmed_vertices, 233u);
  EXPECT_EQ(out->surfels.size() + report.trimmed_vertices, 10242u);
  ASSERT_TRUE(out->surfels.hasColors());
  EXPECT_EQ(surfaceHash(&*out), 0x402261a57840464dull);
}

TEST(GoldenStream, Version2_0GeometryDecodesToTheFrozenSurface) {
  DecompressReport report;
  Result<DecodedSurface> out = decodeFile("golden-v2.0-blob-geometry-400.sfw", 400, &report);
  ASSERT_TRUE(out.ok()) << out.status().toString();
  EXPECT_EQ(report.coded_level, 4);
  EXPECT_EQ(out->surfels.size(), 2562u);
  EXPECT_FALSE(out->surfels.hasColors());
  EXPECT_EQ(surfaceHash(&*out), 0x6d747e565e9d8c48ull);
}

TEST(GoldenStream, Version2_0WithSplitColourDecodesToTheFrozenSurface) {
  DecompressReport report;
  Result<DecodedSurface> out = decodeFile("golden-v2.0-blob-split-color-900.sfw", 900, &report);
  ASSERT_TRUE(out.ok()) << out.status().toString();
  EXPECT_EQ(report.coded_level, 5);
  EXPECT_EQ(report.geometry_stream_bytes, 332u);
  EXPECT_EQ(report.color_stream_bytes, 493u);
  EXPECT_EQ(out->surfels.size(), 10242u);
  ASSERT_TRUE(out->surfels.hasColors());
  EXPECT_EQ(surfaceHash(&*out), 0xe6873c20d0d1400aull);
}

}  // namespace
}  // namespace surfelwave
