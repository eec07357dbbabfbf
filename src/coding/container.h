// Internal: the .sfw container (docs/FORMAT.md): magic, format version, the header the decoder
// needs to invert the transform chain, CRC-32 over the header and over the coefficient stream.
// The stream is embedded, so a file cut inside the stream is still readable: the view says how
// many stream bytes are present and whether the stream checksum could be verified.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "surfelwave/status.h"

namespace surfelwave {

inline constexpr uint8_t kFormatMajor = 1;
inline constexpr uint8_t kFormatMinor = 8;  // a file is written as the oldest minor version that has its flags (writeContainer)
inline constexpr int kMaxLevel = 10;
inline constexpr int kMaxChannels = 8;

enum ChannelLayout : uint8_t { kLayoutGeometry = 1, kLayoutColor = 2 };
// Header flags (version 1.1). kFlagTrimMask: the stream starts with a hole-trimming mask.
// kFlagLocalFrames: the geometry wavelet coefficients are in local frames (docs/FORMAT.md §4.4).
// kFlagSplitColor (1.2): geometry and colour are two zerotree streams, interleaved (§3.2); the
// header then carries the colour share and the two stream lengths. kFlagSnapMask (1.3): after the
// hole mask, a mask of the vertices that geometry refinement above the grid level snaps (§3.3).
// kFlagOutlierMask (1.4): after those, a mask of the decoded vertices the decoder drops (§3.4).
// kFlagDeferredMasks (1.5): the snap and outlier masks follow the first P coefficient bytes
// instead (§3.5), so that a shorter prefix decodes without them. Version 1.6 (no new flag): a mask's
// flags may be modelled with their same-level neighbours too, per bit 7 of its level byte (§3.1).
// kFlagDeferredTrimMask (1.7): the deferred blocks start with a hole mask, which replaces the one
// at the stream's start if there is one, so that a prefix before them trims with the coarse mask
// or not at all (§3.1, §3.5). kFlagRefine (1.8): the encoder found the surface refined one level
// above the coded one closer to its input, and the reference decoder outputs that level by default.
enum ContainerFlags : uint8_t {
  kFlagTrimMask = 1,
  kFlagLocalFrames = 2,
  kFlagSplitColor = 4,
  kFlagSnapMask = 8,
  kFlagOutlierMask = 16,
  kFlagDeferredMasks = 32,
  kFlagDeferredTrimMask = 64,
  kFlagRefine = 128
};

struct ContainerHeader {
  uint8_t major = kFormatMajor;
  uint8_t minor = kFormatMinor;
  uint32_t surfel_count = 0;   // input surfels: the denominator of bits per surfel
  uint8_t level = 0;           // icosphere level J of the coded grid
  uint8_t layout = 0;          // ChannelLayout bits; channels = 3 per bit
  uint8_t flags = 0;           // ContainerFlags bits (0 in version 1.0)
  Eigen::Vector3f center = Eigen::Vector3f::Zero();  // geometry is coded as (p − center) / scale
  float scale = 1.0f;                                // the bounding-box diagonal d_bb
  float color_weight = 1.0f;                         // colour is coded as color × color_weight
  std::vector<float> klt_mean;                       // channels
  std::vector<int16_t> klt_basis;                    // channels², row-major, entry × 2^-14
  // With kFlagSplitColor: the colour share × 2^16, the colour's grid level (≥ level: colour may be
  // sampled finer than the geometry), and the lengths of the two interleaved streams.
  uint16_t color_share = 0;
  uint8_t color_level = 0;
  uint32_t geometry_stream_bytes = 0;
  uint32_t color_stream_bytes = 0;
  uint32_t stream_size = 0;                          // bytes of the complete coefficient stream
  uint32_t stream_crc = 0;                           // CRC-32 of the complete coefficient stream

  int channels() const { return 3 * (((layout & kLayoutGeometry) != 0) + ((layout & kLayoutColor) != 0)); }
  Eigen::MatrixXd kltBasis() const;  // channels × channels, dequantised
};

// Bytes of a header with `channels` channels (version 1.0/1.1, or 1.2 with split colour streams);
// the stream starts right after it.
std::size_t containerHeaderSize(int channels, bool split_color = false);

// header (with stream_size and stream_crc filled in from `stream`) followed by the stream.
std::vector<uint8_t> writeContainer(ContainerHeader header, const uint8_t* stream, std::size_t stream_size);

struct ContainerView {
  ContainerHeader header;
  const uint8_t* stream = nullptr;  // points into the caller's buffer
  std::size_t stream_available = 0;  // ≤ header.stream_size
  bool truncated = false;            // stream_available < header.stream_size: the checksum was not verified
  std::size_t trailing_bytes = 0;    // bytes after the stream, ignored
};

// Parses and checks a container held in [data, data + size). `name` is used in messages.
// kUnknownFormat (no magic), kNewerVersion, kTruncated (cut inside the header),
// kCorruptStream (a checksum mismatch or a field no encoder writes).
Result<ContainerView> readContainer(const uint8_t* data, std::size_t size, const std::string& name = "stream");

}  // namespace surfelwave
