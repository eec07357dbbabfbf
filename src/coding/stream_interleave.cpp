#include "coding/stream_interleave.h"

#include <algorithm>
#include <cmath>

#include "coding/zerotree.h"

namespace surfelwave {
namespace {

// Walks the schedule over the first `total` bytes, calling take(is_color) for each.
template <class Take>
void walkSchedule(std::size_t total, uint16_t share, std::size_t geometry_bytes, std::size_t color_bytes, Take take) {
  const std::size_t geometry_head = std::min(geometry_bytes, kZerotreeHeaderBytes);
  const std::size_t color_head = std::min(color_bytes, kZerotreeHeaderBytes);
  total = std::min(total, geometry_bytes + color_bytes);
  std::size_t k = 0;
  for (; k < total && k < geometry_head; ++k) take(false);
  for (; k < total && k < geometry_head + color_head; ++k) take(true);
  // The payloads: colour byte c + 1 goes out once c + 1 ≤ F × (payload bytes so far).
  const std::size_t geometry_rest = geometry_bytes - geometry_head, color_rest = color_bytes - color_head;
  std::size_t g = 0, c = 0;
  for (std::size_t payload = 1; k < total; ++k, ++payload) {
    const bool color = c < color_rest && (g >= geometry_rest || uint64_t(c + 1) * 65536u <= uint64_t(share) * payload);
    take(color);
    color ? ++c : ++g;
  }
}

}  // namespace

uint16_t quantiseShare(double share) {
  return uint16_t(std::clamp(std::lround(share * 65536.0), 0L, 65535L));
}

InterleavedCounts interleavedCounts(std::size_t total, uint16_t share, std::size_t geometry_bytes, std::size_t color_bytes) {
  InterleavedCounts counts;
  walkSchedule(total, share, geometry_bytes, color_bytes, [&](bool color) { color ? ++counts.color : ++counts.geometry; });
  return counts;
}

std::vector<uint8_t> interleaveStreams(const std::vector<uint8_t>& geometry, const std::vector<uint8_t>& color,
                                       uint16_t share, std::size_t budget) {
  std::vector<uint8_t> out;
  out.reserve(std::min(budget, geometry.size() + color.size()));
  std::size_t g = 0, c = 0;
  walkSchedule(budget, share, geometry.size(), color.size(),
               [&](bool is_color) { out.push_back(is_color ? color[c++] : geometry[g++]); });
  return out;
}

void deinterleaveStreams(const uint8_t* data, std::size_t size, uint16_t share, std::size_t geometry_bytes,
                         std::size_t color_bytes, std::vector<uint8_t>& geometry, std::vector<uint8_t>& color) {
  geometry.clear();
  color.clear();
  std::size_t k = 0;
  walkSchedule(size, share, geometry_bytes, color_bytes,
               [&](bool is_color) { (is_color ? color : geometry).push_back(data[k++]); });
}

}  // namespace surfelwave
