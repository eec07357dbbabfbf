// Internal: counter-based random numbers (splitmix64 finaliser), so value k of a stream depends
// only on (stream, k): identical on every platform and for every thread count.
#pragma once

#include <cstdint>

namespace surfelwave {

constexpr uint64_t kGolden = 0x9e3779b97f4a7c15ull;

inline uint64_t mix64(uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

// The k-th uniform double in [0, 1) of the stream `base`, with 53 random bits.
inline double uniformAt(uint64_t base, uint64_t k) {
  return static_cast<double>(mix64(base + (k + 1) * kGolden) >> 11) * 0x1.0p-53;
}

}  // namespace surfelwave
