// Adaptive binary range coder with prefix decoding; see arithmetic_coder.h. Encoder and decoder
// split the interval with the same integer formula, splitBound(): bit 0 takes the lower part.
#include "coding/arithmetic_coder.h"

#include <cassert>

namespace surfelwave {
namespace {

constexpr uint32_t kTop = 1u << 24;  // the range is renormalised to at least this

uint32_t splitBound(uint32_t range, uint16_t p0) {
  // In (0, range) for p0 in [1, 65535] and range >= 2^24.
  return static_cast<uint32_t>((static_cast<uint64_t>(range) * p0) >> 16);
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Encoder

ArithmeticEncoder::ArithmeticEncoder(std::vector<uint8_t>* out) : out_(out), start_(out->size()) {}

void ArithmeticEncoder::encode(int bit, BitModel& model) {
  const uint32_t bound = splitBound(range_, model.p0);
  if (bit) {
    low_ += bound;
    range_ -= bound;
  } else {
    range_ = bound;
  }
  model.update(bit);
  normalize();
}

void ArithmeticEncoder::encodeBypass(int bit) {
  const uint32_t bound = range_ >> 1;
  if (bit) {
    low_ += bound;
    range_ -= bound;
  } else {
    range_ = bound;
  }
  normalize();
}

void ArithmeticEncoder::normalize() {
  while (range_ < kTop) {
    range_ <<= 8;
    shiftLow();
  }
}

// Moves the top byte of the 32-bit window out. A byte is written only when no carry can reach it
// any more; runs of 0xFF wait with it.
void ArithmeticEncoder::shiftLow() {
  if (low_ < 0xFF000000u || low_ >= (uint64_t{1} << 32)) {
    const uint8_t carry = static_cast<uint8_t>(low_ >> 32);
    // Without a cached byte there is nothing a carry could reach: the interval never leaves [0, 1).
    if (has_cache_) out_->push_back(static_cast<uint8_t>(cache_ + carry));
    for (; pending_ff_ > 0; --pending_ff_) out_->push_back(static_cast<uint8_t>(0xFF + carry));
    cache_ = static_cast<uint8_t>(low_ >> 24);
    has_cache_ = true;
  } else {
    ++pending_ff_;
  }
  low_ = (low_ << 8) & 0xFFFFFFFFu;
}

void ArithmeticEncoder::finish() {
  // Nothing coded (the range only equals 2^32 − 1 before the first symbol): the empty stream
  // already decodes to the empty sequence.
  if (range_ == 0xFFFFFFFFu) return;
  // Pick the value v with the fewest significant bytes in the window such that every continuation
  // of those bytes lies in [low, low + range): v a multiple of 2^24 (one byte) if the interval holds
  // a whole such block, else of 2^16, which it always holds since range >= 2^24.
  const uint64_t end = low_ + range_;
  int bytes = 1;
  uint64_t step = uint64_t{1} << 24;
  uint64_t v = (low_ + step - 1) & ~(step - 1);
  if (v + step > end) {
    bytes = 2;
    step = uint64_t{1} << 16;
    v = (low_ + step - 1) & ~(step - 1);
  }
  assert(v + step <= end);
  low_ = v;
  // `bytes` shifts bring the chosen bytes into the cache chain; one more writes the last of them.
  for (int i = 0; i <= bytes; ++i) shiftLow();
  has_cache_ = false;
}

// ---------------------------------------------------------------------------------------------
// Decoder

ArithmeticDecoder::ArithmeticDecoder(const uint8_t* data, std::size_t size) : data_(data), size_(size) {
  for (int i = 0; i < 4; ++i) shiftIn();
  if (code_max_ > range_ - 1) code_max_ = range_ - 1;
  if (code_min_ > code_max_) exhausted_ = true;  // first bytes no encoder writes: not a stream
}

void ArithmeticDecoder::shiftIn() {
  const bool known = pos_ < size_;
  const uint32_t byte = known ? data_[pos_] : 0u;
  code_min_ = (code_min_ << 8) | byte;
  code_max_ = (code_max_ << 8) | (known ? byte : 0xFFu);
  if (known) ++pos_;
}

bool ArithmeticDecoder::decide(uint32_t bound, int* bit) {
  if (exhausted_) return false;
  if (code_max_ < bound) {
    *bit = 0;
    range_ = bound;
  } else if (code_min_ >= bound) {
    *bit = 1;
    code_min_ -= bound;
    code_max_ -= bound;
    range_ -= bound;
  } else {
    exhausted_ = true;
    return false;
  }
  normalize();
  return true;
}

bool ArithmeticDecoder::decode(BitModel& model, int* bit) {
  if (!decide(splitBound(range_, model.p0), bit)) return false;
  model.update(*bit);
  return true;
}

bool ArithmeticDecoder::decodeBypass(int* bit) { return decide(range_ >> 1, bit); }

void ArithmeticDecoder::normalize() {
  // code_min <= code_max < range holds from the constructor on and survives the shift.
  while (range_ < kTop) {
    range_ <<= 8;
    shiftIn();
  }
}

}  // namespace surfelwave
