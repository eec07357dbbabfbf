// A frozen .sfw (format 1.0, made once by `surfelwave compress` of a generated ellipsoid at 400
// bytes) must keep decoding to the same surface: the hashes change only with a format version.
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

TEST(GoldenStream, Version1DecodesToTheFrozenSurface) {
  Result<std::string> bytes = readFile(std::string(SURFELWAVE_TEST_DATA) + "/golden-v1.0-ellipsoid-color-400.sfw");
  ASSERT_TRUE(bytes.ok()) << bytes.status().toString();
  ASSERT_EQ(bytes->size(), 400u);
  DecompressReport report;
  Result<DecodedSurface> out =
      decompress(reinterpret_cast<const uint8_t*>(bytes->data()), bytes->size(), {}, &report);
  ASSERT_TRUE(out.ok()) << out.status().toString();
  EXPECT_EQ(report.coded_level, 4);
  EXPECT_EQ(out->surfels.size(), 2562u);
  ASSERT_TRUE(out->surfels.hasColors());
  // Positions rounded to float, colours to 8 bits: what a PLY of the result holds.
  uint64_t h = fnv1a(nullptr, 0);
  for (std::size_t i = 0; i < out->surfels.size(); ++i) {
    const Eigen::Vector3f p = out->surfels.position[i].cast<float>();
    h = fnv1a(p.data(), sizeof(float) * 3, h);
    uint8_t rgb[3];
    for (int k = 0; k < 3; ++k) rgb[k] = uint8_t(std::lround(out->surfels.color[i][k] * 255.0f));
    h = fnv1a(rgb, 3, h);
  }
  EXPECT_EQ(h, 0xab8edfc3079588bdull);
}

}  // namespace
}  // namespace surfelwave
