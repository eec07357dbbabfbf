// Internal: large buffers that fault in as transparent huge pages. A fresh allocation faults in
// one 4 KiB page at a time, and on a virtual machine each fault costs microseconds: filling a
// few hundred MB that way took longer than the work done in them (the graph build of 1.28M
// surfels, same code, with huge pages forced on and off: 2.0–2.7 s against 4.4–6.3 s). Advice
// only: results do not change.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#ifdef __linux__
#include <sys/mman.h>
#endif

namespace surfelwave {

// Asks the kernel for huge pages on v's capacity when that is large (call before the memory is
// first written).
template <class T>
void adviseHuge(std::vector<T>& v) {
#ifdef __linux__
  constexpr std::size_t kLarge = std::size_t{4} << 20, kPage = 4096;
  const std::size_t bytes = v.capacity() * sizeof(T);
  if (bytes < kLarge) return;
  const auto begin = reinterpret_cast<std::uintptr_t>(v.data());
  const std::uintptr_t first = (begin + kPage - 1) & ~std::uintptr_t{kPage - 1};
  const std::uintptr_t last = (begin + bytes) & ~std::uintptr_t{kPage - 1};
  if (last > first) madvise(reinterpret_cast<void*>(first), last - first, MADV_HUGEPAGE);
#endif
}

// Reserves room for n elements and, when that is large, asks the kernel for huge pages on it
// before the new memory is first written (the old elements are copied in after the advice).
template <class T>
void reserveHuge(std::vector<T>& v, std::size_t n) {
  if (n <= v.capacity()) return;
  std::vector<T> bigger;
  bigger.reserve(n);
  adviseHuge(bigger);
  bigger.insert(bigger.end(), v.begin(), v.end());
  v.swap(bigger);
}

// resize() after reserveHuge(): the new elements are written into huge pages.
template <class T>
void resizeHuge(std::vector<T>& v, std::size_t n, const T& value = T()) {
  reserveHuge(v, n);
  v.resize(n, value);
}

}  // namespace surfelwave
