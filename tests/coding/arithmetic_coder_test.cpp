// Adaptive binary range coder: exact round trips, size against the empirical entropy, and the
// prefix rule — every prefix of a stream, copied into a buffer of exactly its size (so the address
// sanitizer sees any over-read), decodes to a prefix of the coded symbols, no shorter than the one
// a shorter prefix gives, and the whole stream to all of them.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "coding/arithmetic_coder.h"
#include "util/random.h"

namespace surfelwave {
namespace {

// A symbol sequence: each symbol is a bit, coded with model `context` or, if context < 0, bypass.
struct Symbols {
  std::vector<int> bits;
  std::vector<int> contexts;
  int context_count = 0;
};

// Biased bits over `contexts` models, P(1) of model k spread over [0.01, 0.99]; every
// `bypass_every`-th symbol (0: none) is a bypass bit.
Symbols biasedSymbols(std::size_t count, int contexts, uint64_t seed, int bypass_every = 0) {
  Symbols s;
  s.context_count = contexts;
  std::vector<double> p_one(contexts);
  for (int k = 0; k < contexts; ++k) p_one[k] = 0.01 + 0.98 * uniformAt(seed, k);
  for (std::size_t i = 0; i < count; ++i) {
    const int k = static_cast<int>(uniformAt(seed + 1, i) * contexts);
    const bool bypass = bypass_every > 0 && i % bypass_every == 0;
    s.contexts.push_back(bypass ? -1 : k);
    s.bits.push_back(uniformAt(seed + 2, i) < (bypass ? 0.5 : p_one[k]) ? 1 : 0);
  }
  return s;
}

std::vector<uint8_t> encodeSymbols(const Symbols& s) {
  std::vector<uint8_t> out;
  ArithmeticEncoder encoder(&out);
  std::vector<BitModel> models(s.context_count);
  for (std::size_t i = 0; i < s.bits.size(); ++i) {
    if (s.contexts[i] < 0)
      encoder.encodeBypass(s.bits[i]);
    else
      encoder.encode(s.bits[i], models[s.contexts[i]]);
  }
  encoder.finish();
  EXPECT_EQ(encoder.bytesWritten(), out.size());
  return out;
}

// Decodes until the decoder is exhausted or every symbol is back; returns how many came back and
// fails the test at the first wrong one.
std::size_t decodeSymbols(const Symbols& s, const std::vector<uint8_t>& bytes) {
  ArithmeticDecoder decoder(bytes.data(), bytes.size());
  std::vector<BitModel> models(s.context_count);
  for (std::size_t i = 0; i < s.bits.size(); ++i) {
    int bit = -1;
    const bool ok = s.contexts[i] < 0 ? decoder.decodeBypass(&bit) : decoder.decode(models[s.contexts[i]], &bit);
    if (!ok) {
      EXPECT_TRUE(decoder.exhausted());
      EXPECT_EQ(bit, -1) << "an undetermined decode must leave the bit alone";
      int again = 0;
      EXPECT_FALSE(decoder.decodeBypass(&again)) << "exhausted is final";
      return i;
    }
    if (bit != s.bits[i]) {
      ADD_FAILURE() << "symbol " << i << " of " << s.bits.size() << " decoded wrong from " << bytes.size() << " bytes";
      return i;
    }
  }
  return s.bits.size();
}

double empiricalEntropyBytes(const Symbols& s) {
  std::vector<double> ones(s.context_count, 0.0), total(s.context_count, 0.0);
  double bits = 0.0;
  for (std::size_t i = 0; i < s.bits.size(); ++i) {
    if (s.contexts[i] < 0) {
      bits += 1.0;
      continue;
    }
    ones[s.contexts[i]] += s.bits[i];
    total[s.contexts[i]] += 1.0;
  }
  for (int k = 0; k < s.context_count; ++k) {
    const double p = total[k] > 0 ? ones[k] / total[k] : 0.0;
    if (p > 0.0 && p < 1.0) bits -= total[k] * (p * std::log2(p) + (1 - p) * std::log2(1 - p));
  }
  return bits / 8.0;
}

// Every prefix length, each in a fresh buffer of exactly that size.
void expectPrefixRule(const Symbols& s) {
  const std::vector<uint8_t> full = encodeSymbols(s);
  std::size_t previous = 0;
  for (std::size_t length = 0; length <= full.size(); ++length) {
    const std::vector<uint8_t> prefix(full.begin(), full.begin() + static_cast<std::ptrdiff_t>(length));
    const std::size_t decoded = decodeSymbols(s, prefix);
    ASSERT_GE(decoded, previous) << "prefix of " << length << " bytes";
    previous = decoded;
    if (length < full.size()) {
      ASSERT_LT(decoded, s.bits.size()) << "the flush is minimal: every byte is needed";
    }
  }
  EXPECT_EQ(previous, s.bits.size());
}

TEST(ArithmeticCoder, RoundTripOfBiasedBitsWithManyContexts) {
  const Symbols s = biasedSymbols(200000, 64, 7, 5);
  const std::vector<uint8_t> bytes = encodeSymbols(s);
  EXPECT_EQ(decodeSymbols(s, bytes), s.bits.size());
}

TEST(ArithmeticCoder, SizeIsWithinOnePercentOfTheEntropy) {
  // Stationary sources: the adaptive models cost 0.4–0.6 % over the empirical entropy (measured).
  for (auto [count, contexts] : {std::pair<std::size_t, int>{1000000, 16}, {200000, 64}}) {
    const Symbols s = biasedSymbols(count, contexts, 11);
    const double entropy = empiricalEntropyBytes(s);
    const double bytes = static_cast<double>(encodeSymbols(s).size());
    EXPECT_GT(bytes, 0.999 * entropy) << count << " symbols, " << contexts << " contexts";
    EXPECT_LT(bytes, 1.01 * entropy) << count << " symbols, " << contexts << " contexts";
  }
  // Bypass bits cost one bit each, plus the 1–2 byte flush.
  Symbols bypass;
  for (int i = 0; i < 8000; ++i) {
    bypass.bits.push_back(uniformAt(3, i) < 0.5 ? 1 : 0);
    bypass.contexts.push_back(-1);
  }
  const std::size_t bypass_bytes = encodeSymbols(bypass).size();
  EXPECT_GE(bypass_bytes, 1000u);
  EXPECT_LE(bypass_bytes, 1002u);
}

TEST(ArithmeticCoder, EveryPrefixDecodesAPrefixOfTheSymbols) {
  expectPrefixRule(biasedSymbols(4000, 8, 21, 3));  // mixed models and bypass bits
  expectPrefixRule(biasedSymbols(3000, 1, 22));     // one model

  // Long runs of a very probable symbol: many symbols per byte, so one byte decides many.
  Symbols runs;
  runs.context_count = 2;
  for (int i = 0; i < 20000; ++i) {
    runs.contexts.push_back(i % 2);
    runs.bits.push_back(i % 1000 == 999 ? 1 : 0);
  }
  expectPrefixRule(runs);
}

TEST(ArithmeticCoder, BytesWaitingForACarryDecodeAtEveryPrefix) {
  // A 0xFF top byte is held back until it is known whether a carry turns it into 0x00; equiprobable
  // bits make such bytes (1 in 256) and carries (often). The stream must hold some for the test to
  // mean anything, and must decode at every prefix.
  Symbols s;
  for (int i = 0; i < 24000; ++i) {
    s.bits.push_back(uniformAt(31, i) < 0.5 ? 1 : 0);
    s.contexts.push_back(-1);
  }
  const std::vector<uint8_t> bytes = encodeSymbols(s);
  EXPECT_GE(std::count(bytes.begin(), bytes.end(), uint8_t{0xFF}), 5);
  expectPrefixRule(s);
}

TEST(ArithmeticCoder, EmptyAndGarbageInput) {
  Symbols none;
  EXPECT_TRUE(encodeSymbols(none).empty());

  // Nothing decodes from no bytes.
  ArithmeticDecoder empty(nullptr, 0);
  BitModel model;
  int bit = 0;
  EXPECT_FALSE(empty.decode(model, &bit));
  EXPECT_EQ(model.p0, BitModel().p0);

  // Four 0xFF bytes start no stream: the decoder says so at once.
  const std::vector<uint8_t> ff(4, 0xFF);
  ArithmeticDecoder garbage(ff.data(), ff.size());
  EXPECT_TRUE(garbage.exhausted());

  // Random bytes decode to something, within the buffer, and stop.
  std::vector<uint8_t> noise(64);
  for (std::size_t i = 0; i < noise.size(); ++i) noise[i] = static_cast<uint8_t>(uniformAt(41, i) * 256);
  ArithmeticDecoder decoder(noise.data(), noise.size());
  BitModel models[4];
  int decoded = 0;
  while (decoded < 100000 && decoder.decode(models[decoded % 4], &bit)) ++decoded;
  EXPECT_LT(decoded, 100000);
  EXPECT_GT(decoded, 64);
}

TEST(ArithmeticCoder, ModelsAdaptTowardsTheObservedFrequency) {
  BitModel model;
  for (int i = 0; i < 2000; ++i) model.update(i % 10 == 0 ? 1 : 0);  // P(1) = 0.1
  EXPECT_NEAR(model.p0 / 65536.0, 0.9, 0.03);
  // Fast start: after a few zeros the model already leans to zero.
  BitModel fresh;
  for (int i = 0; i < 4; ++i) fresh.update(0);
  EXPECT_GT(fresh.p0 / 65536.0, 0.75);
  // Probabilities stay strictly inside (0, 1).
  BitModel extreme;
  for (int i = 0; i < 100000; ++i) extreme.update(1);
  EXPECT_GE(extreme.p0, 1);
  for (int i = 0; i < 100000; ++i) extreme.update(0);
  EXPECT_LE(extreme.p0, 65535);
}

}  // namespace
}  // namespace surfelwave
