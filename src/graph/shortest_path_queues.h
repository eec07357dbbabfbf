// Internal: monotone priority queues for Dijkstra with lazy deletion (stale entries are
// skipped by the caller). Keys are non-negative doubles.
#pragma once

#include <algorithm>
#include <array>
#include <bit>
#include <cstdint>
#include <utility>
#include <vector>

namespace surfelwave {

class BinaryHeapQueue {
 public:
  void clear() { heap_.clear(); }
  bool empty() const { return heap_.empty(); }
  void push(double key, uint32_t v) {
    heap_.emplace_back(key, v);
    std::push_heap(heap_.begin(), heap_.end(), std::greater<>());
  }
  std::pair<double, uint32_t> pop() {
    std::pop_heap(heap_.begin(), heap_.end(), std::greater<>());
    const auto top = heap_.back();
    heap_.pop_back();
    return top;
  }

 private:
  std::vector<std::pair<double, uint32_t>> heap_;
};

// Radix heap over the 64-bit pattern of the key: bucket b holds keys whose highest bit that
// differs from the last extracted key is bit b-1 (bucket 0: equal to it). Extraction refills
// bucket 0 from the first non-empty bucket, whose keys all move to lower buckets.
class RadixHeapQueue {
 public:
  void clear() {
    for (auto& b : buckets_) b.clear();
    size_ = 0;
    last_ = 0;
  }
  bool empty() const { return size_ == 0; }
  void push(double key, uint32_t v) {
    const uint64_t bits = std::bit_cast<uint64_t>(key);
    buckets_[bucketOf(bits)].push_back({bits, v});
    ++size_;
  }
  std::pair<double, uint32_t> pop() {
    if (buckets_[0].empty()) refill();
    const Entry e = buckets_[0].back();
    buckets_[0].pop_back();
    --size_;
    return {std::bit_cast<double>(e.key), e.vertex};
  }

 private:
  struct Entry {
    uint64_t key;
    uint32_t vertex;
  };
  int bucketOf(uint64_t bits) const { return bits == last_ ? 0 : 64 - std::countl_zero(bits ^ last_); }
  void refill() {
    int b = 1;
    while (buckets_[b].empty()) ++b;
    uint64_t smallest = buckets_[b][0].key;
    for (const Entry& e : buckets_[b]) smallest = std::min(smallest, e.key);
    last_ = smallest;
    for (const Entry& e : buckets_[b]) buckets_[bucketOf(e.key)].push_back(e);
    buckets_[b].clear();
  }

  std::array<std::vector<Entry>, 65> buckets_;
  std::size_t size_ = 0;
  uint64_t last_ = 0;
};

}  // namespace surfelwave
