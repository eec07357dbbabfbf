// Internal: monotone priority queues for Dijkstra with lazy deletion (stale entries are
// skipped by the caller), keys non-negative doubles; and a prefetch helper for the solvers.
#pragma once

#include <algorithm>
#include <array>
#include <bit>
#include <cstdint>
#include <utility>
#include <vector>

namespace surfelwave {

// Asks for the cache lines of [begin, end) ahead of their use.
template <class T>
void prefetchRange(const T* begin, const T* end) {
  for (const char *p = reinterpret_cast<const char*>(begin), *q = reinterpret_cast<const char*>(end); p < q; p += 64)
    __builtin_prefetch(p);
}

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

// Dial's buckets of width δ = the shortest edge (Dial 1969): a vertex whose key lies in the
// lowest non-empty bucket cannot be improved by another of that bucket (every edge adds ≥ δ), so
// a bucket is taken whole and scanned in any order, and no entry ever moves. Keys live within
// the longest edge of the key being scanned, so a ring of 2^k ≥ longest/δ + 3 buckets holds
// them, with one bit per bucket to find the next non-empty one. Suits graphs whose edge lengths
// span < 4096×; a rounding that puts a key into the bucket being scanned only rescans that vertex.
class BucketQueue {
 public:
  static constexpr std::size_t kMaxBuckets = 4096;

  // False when the lengths do not suit (a zero-length edge, or a span ≥ kMaxBuckets − 3).
  bool configure(double shortest, double longest) {
    if (!(shortest > 0.0) || !(longest / shortest < double(kMaxBuckets - 3))) return false;
    inverse_width_ = 1.0 / shortest;
    std::size_t count = 64;
    while (count < static_cast<std::size_t>(longest / shortest) + 3) count *= 2;
    buckets_.assign(count, {});
    occupied_.assign(count / 64, 0);
    return true;
  }
  void clear() {
    for (std::size_t b = 0; b < buckets_.size(); ++b)
      if (occupied_[b / 64] >> (b % 64) & 1) buckets_[b].clear();
    std::fill(occupied_.begin(), occupied_.end(), 0);
    size_ = 0;
    current_ = 0;
  }
  bool empty() const { return size_ == 0; }
  void push(double key, uint32_t v) {
    const uint64_t index = static_cast<uint64_t>(key * inverse_width_);
    const std::size_t b = index & (buckets_.size() - 1);
    buckets_[b].push_back({key, v});
    occupied_[b / 64] |= uint64_t{1} << (b % 64);
    ++size_;
  }
  // Moves the entries of the lowest non-empty bucket into `batch` (its old contents are dropped;
  // the bucket keeps its storage). The queue must not be empty. Entries pushed meanwhile into
  // the same bucket are taken by the next call.
  void takeLowestBucket(std::vector<std::pair<double, uint32_t>>& batch) {
    std::size_t b = current_;
    if (buckets_[b].empty()) b = current_ = nextOccupied(b);
    batch.clear();
    batch.swap(buckets_[b]);
    occupied_[b / 64] &= ~(uint64_t{1} << (b % 64));
    size_ -= batch.size();
  }

 private:
  // The first occupied bucket at or after b, cyclically (one exists: the queue is not empty).
  // After `words` steps the scan is back at b's word with all its bits, the low ones included.
  std::size_t nextOccupied(std::size_t b) const {
    const std::size_t words = occupied_.size();
    std::size_t w = b / 64;
    uint64_t bits = occupied_[w] & (~uint64_t{0} << (b % 64));
    for (std::size_t step = 0; bits == 0 && step < words; ++step) {
      w = (w + 1) % words;
      bits = occupied_[w];
    }
    return w * 64 + static_cast<std::size_t>(std::countr_zero(bits));
  }

  std::vector<std::vector<std::pair<double, uint32_t>>> buckets_;
  std::vector<uint64_t> occupied_;
  double inverse_width_ = 1.0;
  std::size_t size_ = 0;
  std::size_t current_ = 0;
};

}  // namespace surfelwave
