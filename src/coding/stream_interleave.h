// Internal: two embedded streams (geometry and colour, each a zerotree stream) interleaved into
// one so that every prefix of the result holds a prefix of both (docs/FORMAT.md §3.2). The
// schedule is a pure function of the share and the two lengths, so the decoder can split any
// prefix without markers: first the two 7-byte stream headers, then byte by byte the colour
// stream takes the share of the bytes so far, and once either stream ends the other takes the rest.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace surfelwave {

// The colour share as the file stores it: F × 2^16, F in [0, 1).
uint16_t quantiseShare(double share);
inline double shareOf(uint16_t share) { return double(share) / 65536.0; }

struct InterleavedCounts {
  std::size_t geometry = 0;
  std::size_t color = 0;
};

// How many bytes of each stream the first `total` interleaved bytes hold, for streams of
// geometry_bytes and color_bytes bytes. Cost O(total).
InterleavedCounts interleavedCounts(std::size_t total, uint16_t share, std::size_t geometry_bytes, std::size_t color_bytes);

// The first min(budget, |geometry| + |color|) bytes of the interleaved stream.
std::vector<uint8_t> interleaveStreams(const std::vector<uint8_t>& geometry, const std::vector<uint8_t>& color,
                                       uint16_t share, std::size_t budget);

// Splits data[0 .. size), a prefix of interleaveStreams(geometry, color, share, ·) with streams of
// geometry_bytes and color_bytes bytes, into the prefixes of the two streams it holds.
void deinterleaveStreams(const uint8_t* data, std::size_t size, uint16_t share, std::size_t geometry_bytes,
                         std::size_t color_bytes, std::vector<uint8_t>& geometry, std::vector<uint8_t>& color);

}  // namespace surfelwave
