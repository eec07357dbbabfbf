#include "coding/stream_interleave.h"

#include <gtest/gtest.h>

#include "coding/zerotree.h"

namespace surfelwave {
namespace {

std::vector<uint8_t> bytesFrom(uint8_t first, std::size_t n) {
  std::vector<uint8_t> v(n);
  for (std::size_t i = 0; i < n; ++i) v[i] = uint8_t(first + i);
  return v;
}

bool isPrefix(const std::vector<uint8_t>& part, const std::vector<uint8_t>& whole) {
  return part.size() <= whole.size() && std::equal(part.begin(), part.end(), whole.begin());
}

TEST(StreamInterleave, EveryPrefixSplitsIntoPrefixesOfBothStreams) {
  const std::vector<uint8_t> geometry = bytesFrom(0, 300), color = bytesFrom(100, 120);
  const uint16_t share = quantiseShare(0.25);
  const std::vector<uint8_t> all = interleaveStreams(geometry, color, share, SIZE_MAX);
  ASSERT_EQ(all.size(), 420u);
  for (std::size_t cut = 0; cut <= all.size(); ++cut) {
    std::vector<uint8_t> g, c;
    deinterleaveStreams(all.data(), cut, share, geometry.size(), color.size(), g, c);
    ASSERT_EQ(g.size() + c.size(), cut);
    ASSERT_TRUE(isPrefix(g, geometry)) << cut;
    ASSERT_TRUE(isPrefix(c, color)) << cut;
    const InterleavedCounts counts = interleavedCounts(cut, share, geometry.size(), color.size());
    EXPECT_EQ(counts.geometry, g.size());
    EXPECT_EQ(counts.color, c.size());
    // A budget-limited interleave is the prefix itself.
    ASSERT_EQ(interleaveStreams(geometry, color, share, cut), std::vector<uint8_t>(all.begin(), all.begin() + cut));
  }
  std::vector<uint8_t> g, c;
  deinterleaveStreams(all.data(), all.size(), share, geometry.size(), color.size(), g, c);
  EXPECT_EQ(g, geometry);
  EXPECT_EQ(c, color);
}

TEST(StreamInterleave, BothHeadersComeFirstThenTheShareThenTheRest) {
  const std::size_t h = kZerotreeHeaderBytes;
  const uint16_t share = quantiseShare(0.25);
  // The two headers.
  EXPECT_EQ(interleavedCounts(h, share, 1000, 1000).geometry, h);
  EXPECT_EQ(interleavedCounts(2 * h, share, 1000, 1000).color, h);
  // Then exactly a quarter of the payload bytes are colour.
  const InterleavedCounts quarter = interleavedCounts(2 * h + 400, share, 1000, 1000);
  EXPECT_EQ(quarter.color, h + 100);
  EXPECT_EQ(quarter.geometry, h + 300);
  // A stream that ends leaves the rest to the other.
  const InterleavedCounts short_color = interleavedCounts(2 * h + 400, share, 1000, h + 20);
  EXPECT_EQ(short_color.color, h + 20);
  EXPECT_EQ(short_color.geometry, h + 380);
  const InterleavedCounts short_geometry = interleavedCounts(2 * h + 400, share, h + 50, 1000);
  EXPECT_EQ(short_geometry.geometry, h + 50);
  EXPECT_EQ(short_geometry.color, h + 350);
  // Share 0: colour gets its header only.
  EXPECT_EQ(interleavedCounts(500, 0, 1000, 1000).color, h);
  EXPECT_EQ(quantiseShare(0.0), 0);
  EXPECT_EQ(quantiseShare(0.5), 32768);
  EXPECT_EQ(quantiseShare(1.0), 65535);
  EXPECT_DOUBLE_EQ(shareOf(32768), 0.5);
}

}  // namespace
}  // namespace surfelwave
