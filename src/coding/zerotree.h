// Internal: embedded zerotree coding of wavelet coefficients on a CoefficientTree — SPIHT
// (Said & Pearlman 1996) with an adaptive binary arithmetic coder, all channels sharing one
// threshold sequence (ALGORITHMS.md §2.3–2.5). The format is described at the top of zerotree.cpp.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "coding/coefficient_tree.h"
#include "surfelwave/status.h"

namespace surfelwave {

// Bytes of the stream's own header; a stream cut inside it does not decode (kTruncated).
inline constexpr std::size_t kZerotreeHeaderBytes = 7;
// Most bit-planes a stream can carry.
inline constexpr int kZerotreeMaxPlanes = 64;
// Most channels a stream can carry.
inline constexpr int kZerotreeMaxChannels = 255;

struct ZerotreeEncodeOptions {
  // The output is cut to exactly min(byte_budget, full size) bytes (header included); the encoder
  // stops coding as soon as the budget is reached.
  std::size_t byte_budget = SIZE_MAX;
  // Bit-planes stop after the first one whose threshold T is <= this. 0 means: for integer-valued
  // input down to T = 1 (lossless), otherwise down to T = 2^-30 · T0. Planes always stop early
  // once every coefficient is exact, and after at most kZerotreeMaxPlanes.
  double lowest_threshold = 0.0;
};

struct ZerotreeStats {
  std::size_t bytes = 0;        // size of the output
  int planes = 0;               // planes coded completely before the budget stopped the encoder
  std::size_t significant = 0;  // coefficients (over all channels) significant when it stopped
  std::size_t symbols = 0;      // binary symbols coded, bypass ones included
};

// Codes `coefficients` (tree.nodeCount() × C, column-major, one column per channel, 1 <= C <= 255,
// finite, already weighted by the caller) as an embedded stream: every prefix of it decodes to a
// coarser approximation. The stream is a 7-byte header (format version, C, a check value of the
// tree, top exponent e0 with T0 = 2^e0 > max |c| / 2, plane count, exact flag), then the
// arithmetic-coded SPIHT passes. Deterministic. Cost: O(nodes · C) to set up, then a few ns per
// coded symbol.
std::vector<uint8_t> encodeZerotree(const Eigen::MatrixXd& coefficients, const CoefficientTree& tree,
                                    const ZerotreeEncodeOptions& options = {}, ZerotreeStats* stats = nullptr);

struct ZerotreeDecoded {
  Eigen::MatrixXd coefficients;  // tree.nodeCount() × channels; coefficients never seen are 0
  bool complete = false;         // every plane of the stream decoded (then: lossless if the stream was)
  int planes_completed = 0;      // bit-planes decoded in full, over all channels
  std::size_t symbols = 0;       // binary symbols decoded
};

// Decodes data[0 .. size), which may be any prefix of an encodeZerotree() stream: a cut after the
// header gives the reconstruction of the symbols those bytes determine (complete = false).
// Errors: kTruncated (cut inside the header), kCorruptStream (not a zerotree stream),
// kUnsupported (a newer format version), kStreamMismatch (made for another tree or channel count),
// kInvalidArgument (channels outside 1..255). Never reads past `size`; on garbage it returns an
// error or some finite reconstruction, with work and memory bounded by the tree size.
// Cost: O(nodes · channels) plus a few ns per decoded symbol.
Result<ZerotreeDecoded> decodeZerotree(const uint8_t* data, std::size_t size, const CoefficientTree& tree, int channels);

}  // namespace surfelwave
