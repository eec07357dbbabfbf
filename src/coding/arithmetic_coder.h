// Internal: adaptive binary arithmetic coder (a range coder in the style of Subbotin / LZMA:
// 32-bit range, byte-wise output with delayed carry), written for embedded streams.
//
// Departures from the usual range coder, both for the zerotree's "cut the file anywhere" use:
// - No leading zero byte and a minimal flush (1–2 bytes after the pending ones): the stream is the
//   shortest byte string whose every continuation lies in the final coding interval.
// - The decoder works on any prefix of a stream. It never reads past `size`; a missing byte is
//   unknown, so the decoder tracks the code value as an interval [code_min, code_max] (missing bytes
//   read as 0x00 and as 0xFF). A decision is decoded only when both ends agree, i.e. when the
//   available bytes determine it; at the first undetermined decision the decoder is exhausted and
//   decodes nothing more. A prefix of L bytes therefore yields a prefix of the coded symbols, its
//   length non-decreasing in L, and the whole stream yields every symbol.
//
// Probabilities are 16-bit (P(bit = 0) in units of 2^-16) with a count-driven adaptation rate:
// the k-th update of a model moves it by about 1/(k + 2) (a Krichevsky–Trofimov-like start), until
// the rate settles at 2^-kBitModelMaxShift. On zerotree streams of wavelet-like test signals
// (lossless size, level 6, 3 channels) it beat a fixed shift of 4, 5, 6, 7 by 2.0, 0.75, 0.35,
// 0.4 % and a two-speed mix (mean of shifts 4 and 6 or 7) by 0.6–0.8 %; settling at 5 or 6 cost
// 0.7 and 0.16 %, at 8 the same as 7.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace surfelwave {

// Slowest adaptation rate of a BitModel: p moves by 2^-kBitModelMaxShift of the error per update.
inline constexpr int kBitModelMaxShift = 7;

// One adaptive binary context. Encoder and decoder update it identically; start both from the
// default state.
struct BitModel {
  uint16_t p0 = 0x8000;  // P(bit = 0) · 2^16, always in [1, 65535]
  uint8_t count = 0;     // updates seen, saturating; sets the adaptation rate

  void update(int bit) {
    // shift = floor(log2(count + 2)), capped: 1, 2, 2, 3, 3, 3, 3, 4, ... up to kBitModelMaxShift.
    constexpr int kSaturate = (1 << kBitModelMaxShift) - 2;
    const int shift = count >= kSaturate ? kBitModelMaxShift : 31 - __builtin_clz(static_cast<unsigned>(count) + 2u);
    if (count < kSaturate) ++count;
    if (bit)
      p0 = static_cast<uint16_t>(p0 - (p0 >> shift));
    else
      p0 = static_cast<uint16_t>(p0 + ((65536u - p0) >> shift));
  }
};

// Appends an arithmetic-coded bit sequence to a byte vector. Cost: a few ns per bit.
class ArithmeticEncoder {
 public:
  // Bytes go to the end of *out (which may already hold, e.g., a header); *out must outlive the encoder.
  explicit ArithmeticEncoder(std::vector<uint8_t>* out);

  // Codes `bit` (0 or 1) with the adaptive model, then updates the model.
  void encode(int bit, BitModel& model);
  // Codes an equiprobable bit (no model).
  void encodeBypass(int bit);
  // Writes the last bytes; afterwards the stream decodes every coded symbol. Call once, then stop.
  void finish();

  // Bytes appended to *out so far. They are final: later symbols and finish() only append. So a
  // caller that wants B bytes may stop as soon as bytesWritten() >= B and cut there.
  std::size_t bytesWritten() const { return out_->size() - start_; }

 private:
  void normalize();
  void shiftLow();

  std::vector<uint8_t>* out_;
  std::size_t start_;
  uint64_t low_ = 0;            // bottom of the interval in the 32-bit window; bit 32 is a pending carry
  uint32_t range_ = 0xFFFFFFFFu;
  uint8_t cache_ = 0;           // last byte not yet written (a carry may still reach it)
  bool has_cache_ = false;
  std::size_t pending_ff_ = 0;  // 0xFF bytes after cache_, also waiting for a possible carry
};

// Decodes what ArithmeticEncoder wrote, from any prefix of it (see the top of the file).
class ArithmeticDecoder {
 public:
  // Reads data[0 .. size) only; data may be null when size is 0. The bytes must outlive the decoder.
  ArithmeticDecoder(const uint8_t* data, std::size_t size);

  // Decodes one bit into *bit and updates the model, or returns false, leaving *bit and the model
  // alone, when the available bytes do not determine the bit. Once false, always false.
  bool decode(BitModel& model, int* bit);
  // The same for an equiprobable bit.
  bool decodeBypass(int* bit);

  bool exhausted() const { return exhausted_; }

 private:
  bool decide(uint32_t bound, int* bit);
  void normalize();
  void shiftIn();  // the next byte into the window, or an unknown one past the end

  const uint8_t* data_;
  std::size_t size_;
  std::size_t pos_ = 0;
  uint32_t range_ = 0xFFFFFFFFu;
  uint32_t code_min_ = 0;  // the code value with every missing byte 0x00 ...
  uint32_t code_max_ = 0;  // ... and 0xFF, clipped to range_ - 1 (a valid stream stays below range_)
  bool exhausted_ = false;
};

}  // namespace surfelwave
