// SPIHT zerotree coder: lossless at full depth, exact budgets, error falling with bytes, every
// prefix of a stream decoded in a buffer of exactly its size (so the address sanitizer sees any
// over-read), header errors with their codes, bit flips, determinism and a frozen golden stream.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "coding/zerotree.h"
#include "coding_test_helpers.h"

namespace surfelwave {
namespace {

using coding_test::icosphereCoefficientTree;
using coding_test::icosphereVertexCount;
using coding_test::waveletLikeCoefficients;

std::vector<uint8_t> prefix(const std::vector<uint8_t>& bytes, std::size_t length) {
  return std::vector<uint8_t>(bytes.begin(), bytes.begin() + static_cast<std::ptrdiff_t>(length));
}

Result<ZerotreeDecoded> decode(const std::vector<uint8_t>& bytes, const CoefficientTree& tree, int channels) {
  return decodeZerotree(bytes.data(), bytes.size(), tree, channels);
}

double squaredError(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) { return (a - b).squaredNorm(); }

uint64_t fnv1a(const void* data, std::size_t size) {
  uint64_t h = 0xcbf29ce484222325ull;
  const auto* bytes = static_cast<const uint8_t*>(data);
  for (std::size_t i = 0; i < size; ++i) {
    h ^= bytes[i];
    h *= 0x100000001b3ull;
  }
  return h;
}

TEST(ZerotreeTestTree, HasTheIcosphereShape) {
  for (int level : {0, 1, 3, 5}) {
    const CoefficientTree tree = icosphereCoefficientTree(level);
    const std::size_t n = tree.nodeCount();
    ASSERT_EQ(n, static_cast<std::size_t>(icosphereVertexCount(level)));
    ASSERT_EQ(tree.roots.size(), 12u);
    std::vector<int> parents(n, 0);
    int root_children = 0;
    for (int32_t r : tree.roots) {
      if (level >= 1) {
        EXPECT_GE(tree.childCount(r), 2);
        EXPECT_LE(tree.childCount(r), 3);
      }
      root_children += tree.childCount(r);
    }
    EXPECT_EQ(root_children, level >= 1 ? 30 : 0);
    for (std::size_t i = 0; i < n; ++i) {
      const int32_t node = static_cast<int32_t>(i);
      if (i >= 12) {
        EXPECT_TRUE(tree.childCount(node) == 0 || tree.childCount(node) == 4) << i;
      }
      for (int32_t k = 0; k < tree.childCount(node); ++k) {
        const int32_t child = tree.childrenOf(node)[k];
        ASSERT_GT(child, node);  // parents precede children
        ++parents[child];
        EXPECT_EQ(tree.band[child], tree.band[i] + 1);
      }
    }
    for (std::size_t i = 12; i < n; ++i) ASSERT_EQ(parents[i], 1) << i;
    // Leaves: exactly the finest level's odd vertices.
    const std::size_t leaves_from = level >= 1 ? static_cast<std::size_t>(icosphereVertexCount(level - 1)) : 0;
    for (std::size_t i = std::max<std::size_t>(leaves_from, 12); i < n; ++i)
      ASSERT_EQ(tree.childCount(static_cast<int32_t>(i)), 0);
  }
}

TEST(Zerotree, LosslessAtFullDepthForIntegers) {
  const CoefficientTree tree = icosphereCoefficientTree(4);
  for (int channels : {1, 3}) {
    const Eigen::MatrixXd c = waveletLikeCoefficients(tree, channels, 3, 3000.0).array().round();
    ZerotreeStats stats;
    const std::vector<uint8_t> bytes = encodeZerotree(c, tree, {}, &stats);
    EXPECT_EQ(stats.bytes, bytes.size());
    Result<ZerotreeDecoded> d = decode(bytes, tree, channels);
    ASSERT_TRUE(d.ok()) << d.status().toString();
    EXPECT_TRUE(d->complete);
    EXPECT_EQ(d->planes_completed, stats.planes);
    EXPECT_EQ(d->symbols, stats.symbols);
    // Planes T0 = 2^e0 down to T = 1 (some coefficient is odd).
    EXPECT_EQ(stats.planes, std::ilogb(c.cwiseAbs().maxCoeff()) + 1);
    EXPECT_GE(stats.planes, 12);
    EXPECT_TRUE((d->coefficients.array() == c.array()).all()) << "max error " << (d->coefficients - c).cwiseAbs().maxCoeff();
    EXPECT_EQ(stats.significant, static_cast<std::size_t>((c.array() != 0).count()));
  }
}

TEST(Zerotree, ExactForDyadicInputAndBoundedByTheLastThreshold) {
  const CoefficientTree tree = icosphereCoefficientTree(3);
  // Multiples of 1/16: exact after the plane T = 1/16, which the default stop reaches.
  const Eigen::MatrixXd c = (waveletLikeCoefficients(tree, 2, 4, 50.0) * 16.0).array().round() / 16.0;
  Result<ZerotreeDecoded> d = decode(encodeZerotree(c, tree), tree, 2);
  ASSERT_TRUE(d.ok());
  EXPECT_TRUE(d->complete);
  EXPECT_TRUE((d->coefficients.array() == c.array()).all());

  // Stopping at a threshold leaves every coefficient within that threshold.
  const double max_abs = c.cwiseAbs().maxCoeff();
  const double t0 = std::ldexp(1.0, std::ilogb(max_abs));
  ZerotreeEncodeOptions options;
  options.lowest_threshold = t0 / 8;  // planes T0, T0/2, T0/4, T0/8
  ZerotreeStats stats;
  Result<ZerotreeDecoded> coarse = decode(encodeZerotree(c, tree, options, &stats), tree, 2);
  ASSERT_TRUE(coarse.ok());
  EXPECT_TRUE(coarse->complete);
  EXPECT_EQ(coarse->planes_completed, 4);
  EXPECT_LT((coarse->coefficients - c).cwiseAbs().maxCoeff(), t0 / 8);
  EXPECT_GT((coarse->coefficients - c).cwiseAbs().maxCoeff(), 0.0);
}

TEST(Zerotree, ExactBudgetsAndErrorFallingWithBytes) {
  const CoefficientTree tree = icosphereCoefficientTree(5);
  const Eigen::MatrixXd c = waveletLikeCoefficients(tree, 3, 8);
  const std::vector<uint8_t> full = encodeZerotree(c, tree);
  ASSERT_GT(full.size(), 4096u);
  double previous = c.squaredNorm();
  for (std::size_t budget = 16; budget < 2 * full.size(); budget *= 2) {
    ZerotreeEncodeOptions options;
    options.byte_budget = budget;
    const std::vector<uint8_t> bytes = encodeZerotree(c, tree, options);
    ASSERT_EQ(bytes.size(), std::min(budget, full.size()));
    // Encoding to a budget is cutting the full stream.
    ASSERT_TRUE(std::equal(bytes.begin(), bytes.end(), full.begin())) << budget;
    Result<ZerotreeDecoded> d = decode(bytes, tree, 3);
    ASSERT_TRUE(d.ok());
    EXPECT_EQ(d->complete, bytes.size() == full.size());
    const double error = squaredError(d->coefficients, c);
    EXPECT_LT(error, previous) << budget << " bytes";
    previous = error;
  }
  // The default stop for real-valued input is T0 · 2^-30: relative error far below 1e-12.
  EXPECT_LT(previous, 1e-15 * c.squaredNorm());
}

TEST(Zerotree, EveryPrefixDecodesWithinBounds) {
  const CoefficientTree tree = icosphereCoefficientTree(3);
  const Eigen::MatrixXd c = waveletLikeCoefficients(tree, 3, 5).array().round();
  const std::vector<uint8_t> full = encodeZerotree(c, tree);
  ASSERT_GT(full.size(), 1500u);  // a few kB: ~2.2 kB when measured
  ASSERT_LT(full.size(), 4000u);
  double previous_error = c.squaredNorm();
  std::size_t previous_symbols = 0;
  int previous_planes = 0;
  for (std::size_t length = 0; length <= full.size(); ++length) {
    const std::vector<uint8_t> bytes = prefix(full, length);  // exactly `length` bytes on the heap
    Result<ZerotreeDecoded> d = decode(bytes, tree, 3);
    if (length < kZerotreeHeaderBytes) {
      ASSERT_FALSE(d.ok());
      ASSERT_EQ(d.status().code(), ErrorCode::kTruncated) << d.status().toString();
      continue;
    }
    ASSERT_TRUE(d.ok()) << length << ": " << d.status().toString();
    ASSERT_EQ(d->coefficients.rows(), static_cast<Eigen::Index>(tree.nodeCount()));
    ASSERT_EQ(d->coefficients.cols(), 3);
    ASSERT_GE(d->symbols, previous_symbols) << length;
    ASSERT_GE(d->planes_completed, previous_planes) << length;
    ASSERT_EQ(d->complete, length == full.size()) << length;
    // A refinement bit may move one reconstruction away from its value (the offsets are biased),
    // so byte by byte the error may rise by a hair; measured worst +0.2 %.
    const double error = squaredError(d->coefficients, c);
    ASSERT_LE(error, previous_error * 1.01) << length;
    previous_error = std::min(error, previous_error);
    previous_symbols = d->symbols;
    previous_planes = d->planes_completed;
  }
  EXPECT_EQ(previous_error, 0.0);
}

TEST(Zerotree, HeaderAndMismatchErrors) {
  const CoefficientTree tree = icosphereCoefficientTree(3);
  const Eigen::MatrixXd c = waveletLikeCoefficients(tree, 2, 6);
  const std::vector<uint8_t> bytes = encodeZerotree(c, tree);
  ASSERT_TRUE(decode(bytes, tree, 2).ok());

  auto code = [&](const std::vector<uint8_t>& b, const CoefficientTree& t, int channels) {
    Result<ZerotreeDecoded> d = decode(b, t, channels);
    EXPECT_FALSE(d.ok());
    if (d.ok()) return ErrorCode::kOk;
    EXPECT_EQ(d.status().message().rfind("zerotree ", 0), 0u) << d.status().message();
    return d.status().code();
  };
  for (std::size_t length = 0; length < kZerotreeHeaderBytes; ++length)
    EXPECT_EQ(code(prefix(bytes, length), tree, 2), ErrorCode::kTruncated) << length;
  EXPECT_EQ(code(bytes, tree, 3), ErrorCode::kStreamMismatch);
  EXPECT_EQ(code(bytes, icosphereCoefficientTree(4), 2), ErrorCode::kStreamMismatch);
  CoefficientTree other_bands = tree;
  other_bands.band[100] += 1;
  EXPECT_EQ(code(bytes, other_bands, 2), ErrorCode::kStreamMismatch);
  EXPECT_EQ(code(bytes, tree, 0), ErrorCode::kInvalidArgument);

  std::vector<uint8_t> bad = bytes;
  bad[0] = 0x41;
  EXPECT_EQ(code(bad, tree, 2), ErrorCode::kCorruptStream);
  bad = bytes;
  bad[0] = 0xD2;  // version 2
  EXPECT_EQ(code(bad, tree, 2), ErrorCode::kUnsupported);
  bad = bytes;
  bad[1] = 0;
  EXPECT_EQ(code(bad, tree, 2), ErrorCode::kCorruptStream);
  bad = bytes;
  bad[6] = static_cast<uint8_t>((bad[6] & 0x80) | 65);  // 65 planes
  EXPECT_EQ(code(bad, tree, 2), ErrorCode::kCorruptStream);
  bad = bytes;
  bad[4] = 0x00;  // e0 = 1024
  bad[5] = 0x04;
  EXPECT_EQ(code(bad, tree, 2), ErrorCode::kCorruptStream);
}

TEST(Zerotree, RandomBitFlipsDecodeOrFailCleanly) {
  const CoefficientTree tree = icosphereCoefficientTree(3);
  const Eigen::MatrixXd c = waveletLikeCoefficients(tree, 3, 9);
  ZerotreeEncodeOptions options;
  options.byte_budget = 1500;
  const std::vector<uint8_t> bytes = encodeZerotree(c, tree, options);
  ASSERT_EQ(bytes.size(), 1500u);
  int decoded = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    std::vector<uint8_t> flipped = bytes;
    const std::size_t bit = static_cast<std::size_t>(uniformAt(77, trial) * 8 * flipped.size());
    flipped[bit / 8] ^= static_cast<uint8_t>(1u << (bit % 8));
    Result<ZerotreeDecoded> d = decode(flipped, tree, 3);
    if (!d.ok()) {
      const ErrorCode e = d.status().code();
      ASSERT_TRUE(e == ErrorCode::kCorruptStream || e == ErrorCode::kUnsupported || e == ErrorCode::kStreamMismatch)
          << d.status().toString();
      ASSERT_LT(bit / 8, kZerotreeHeaderBytes) << "only the header can fail";
      continue;
    }
    ++decoded;
    ASSERT_EQ(d->coefficients.rows(), static_cast<Eigen::Index>(tree.nodeCount()));
    ASSERT_TRUE(d->coefficients.allFinite()) << "flip of bit " << bit;
  }
  EXPECT_GT(decoded, 1900);  // the header is 7 of the 1500 bytes
}

TEST(Zerotree, AllZeroEmptyAndTinyBudgets) {
  const CoefficientTree tree = icosphereCoefficientTree(2);
  const Eigen::MatrixXd zero = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(tree.nodeCount()), 2);
  ZerotreeStats stats;
  const std::vector<uint8_t> bytes = encodeZerotree(zero, tree, {}, &stats);
  EXPECT_EQ(bytes.size(), kZerotreeHeaderBytes);
  EXPECT_EQ(stats.planes, 0);
  Result<ZerotreeDecoded> d = decode(bytes, tree, 2);
  ASSERT_TRUE(d.ok());
  EXPECT_TRUE(d->complete);
  EXPECT_EQ(d->coefficients, zero);

  // A budget below the header: the cut header is all there is, and it does not decode.
  const Eigen::MatrixXd c = waveletLikeCoefficients(tree, 2, 1);
  ZerotreeEncodeOptions options;
  options.byte_budget = 3;
  const std::vector<uint8_t> cut = encodeZerotree(c, tree, options, &stats);
  EXPECT_EQ(cut.size(), 3u);
  EXPECT_EQ(decode(cut, tree, 2).status().code(), ErrorCode::kTruncated);
  // The header alone decodes to zeros.
  options.byte_budget = kZerotreeHeaderBytes;
  Result<ZerotreeDecoded> header_only = decode(encodeZerotree(c, tree, options), tree, 2);
  ASSERT_TRUE(header_only.ok());
  EXPECT_FALSE(header_only->complete);
  EXPECT_EQ(header_only->symbols, 0u);
  EXPECT_EQ(header_only->coefficients, Eigen::MatrixXd::Zero(c.rows(), 2));
}

TEST(Zerotree, ChannelsShareOneThresholdSequence) {
  // Channel 1 is 2^-20 of channel 0: a budget that codes channel 0 coarsely leaves channel 1 at zero,
  // and channel 1 starts to arrive only where channel 0 is far finer.
  const CoefficientTree tree = icosphereCoefficientTree(4);
  Eigen::MatrixXd c = waveletLikeCoefficients(tree, 2, 12);
  c.col(1) = c.col(0) * std::ldexp(1.0, -20);
  ZerotreeEncodeOptions options;
  options.byte_budget = 2000;
  Result<ZerotreeDecoded> d = decode(encodeZerotree(c, tree, options), tree, 2);
  ASSERT_TRUE(d.ok());
  EXPECT_GT((d->coefficients.col(0).array() != 0).count(), 500);
  EXPECT_EQ((d->coefficients.col(1).array() != 0).count(), 0);
}

TEST(Zerotree, DeterministicOutput) {
  const CoefficientTree tree = icosphereCoefficientTree(4);
  const Eigen::MatrixXd c = waveletLikeCoefficients(tree, 3, 2);
  ZerotreeEncodeOptions options;
  options.byte_budget = 3000;
  const std::vector<uint8_t> a = encodeZerotree(c, tree, options);
  const std::vector<uint8_t> b = encodeZerotree(c, tree, options);
  EXPECT_EQ(a, b);
  Result<ZerotreeDecoded> da = decode(a, tree, 3);
  Result<ZerotreeDecoded> db = decode(b, tree, 3);
  ASSERT_TRUE(da.ok() && db.ok());
  EXPECT_EQ(da->coefficients, db->coefficients);
}

// The frozen stream of format version 1. These constants change only with a format version bump
// (kVersion in zerotree.cpp) or a deliberate change of the decoder's reconstruction offsets.
TEST(Zerotree, GoldenStreamVersion1) {
  const CoefficientTree tree = icosphereCoefficientTree(4);
  const Eigen::Index n = static_cast<Eigen::Index>(tree.nodeCount());
  Eigen::MatrixXd c(n, 3);
  for (int ch = 0; ch < 3; ++ch)
    for (Eigen::Index i = 0; i < n; ++i) {
      // An integer in [-1000, 1000] from a multiplicative hash, halved per band: dyadic, exact everywhere.
      const uint32_t h = static_cast<uint32_t>(i) * 2654435761u + static_cast<uint32_t>(ch) * 40503u;
      const int v = static_cast<int>((h >> 12) % 2001u) - 1000;
      c(i, ch) = std::ldexp(static_cast<double>(v), -tree.band[i] - ch);
    }
  const std::vector<uint8_t> full = encodeZerotree(c, tree);
  ZerotreeEncodeOptions options;
  options.byte_budget = 2048;
  const std::vector<uint8_t> cut = encodeZerotree(c, tree, options);
  Result<ZerotreeDecoded> lossless = decode(full, tree, 3);
  Result<ZerotreeDecoded> lossy = decode(cut, tree, 3);
  ASSERT_TRUE(lossless.ok() && lossy.ok());
  EXPECT_TRUE(lossless->complete);
  EXPECT_EQ(lossless->coefficients, c);

  // Frozen once the format was final (version 1).
  EXPECT_EQ(full.size(), 10596u);
  EXPECT_EQ(fnv1a(full.data(), full.size()), 7277558393684017757ull);
  EXPECT_EQ(lossy->symbols, 18878u);
  EXPECT_EQ(fnv1a(lossy->coefficients.data(), sizeof(double) * lossy->coefficients.size()), 599083110229812282ull);
}

}  // namespace
}  // namespace surfelwave
