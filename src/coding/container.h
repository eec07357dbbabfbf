// Internal: the .sfw container (docs/FORMAT.md): magic, format version, the header the decoder
// needs to invert the transform chain, CRC-32 over the header and over the coefficient stream.
// The stream is embedded, so a file cut inside the stream is still readable: the view says how
// many stream bytes are present and whether the stream checksum could be verified.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "surfelwave/status.h"

namespace surfelwave {

// Version 2.0 (the compact header) holds every file whose basis is a rotation per three channels:
// geometry alone, or geometry and colour in streams of their own. A file with the paper's joint
// x, y, z, r, g, b KLT is written as 1.x, whose minor is the oldest that has its flags.
inline constexpr uint8_t kFormatMajor = 2;
inline constexpr uint8_t kFormatMinor = 8;  // of version 1 (writeContainer)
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
  // Version 2.0: each three channels' basis is the rotation of a unit quaternion (x, y, z) × 2^-15
  // with w ≥ 0 (rotationBasis gives klt_basis from them), and the geometry's mean is 0.
  std::array<int16_t, 3> geometry_rotation{}, color_rotation{};

  int channels() const { return 3 * (((layout & kLayoutGeometry) != 0) + ((layout & kLayoutColor) != 0)); }
  // Written as 2.0: a basis of rotations, unless major says 1 (a file read from version 1).
  bool compact() const { return major >= 2 && (layout == kLayoutGeometry || (flags & kFlagSplitColor) != 0); }
  Eigen::MatrixXd kltBasis() const;  // channels × channels, dequantised
};

// Bytes of a version 1 header with `channels` channels (1.0/1.1, or 1.2 with split colour
// streams); the stream starts right after it.
std::size_t containerHeaderSize(int channels, bool split_color = false);
// Bytes of the header of a file like `header` (its layout, flags and surfel count).
std::size_t containerHeaderSize(const ContainerHeader& header);

// The quaternion of a 3 × 3 rotation `basis` (y = x · basis), quantised, and the basis that the
// quantised quaternion stands for, row-major in multiples of 2^-14: what encoder and decoder apply.
std::array<int16_t, 3> quantiseRotation(const Eigen::Matrix3d& basis);
std::array<int16_t, 9> rotationBasis(const std::array<int16_t, 3>& rotation);
// The basis of a version-2.0 header: the geometry's rotation (3 × 3), or with split colour the
// 6 × 6 block diagonal of the geometry's and the colour's.
std::vector<int16_t> compactBasis(const std::array<int16_t, 3>& geometry_rotation, bool split,
                                  const std::array<int16_t, 3>& color_rotation);

// header (with stream_size and stream_crc filled in from `stream`) followed by the stream.
std::vector<uint8_t> writeContainer(ContainerHeader header, const uint8_t* stream, std::size_t stream_size);

struct ContainerView {
  ContainerHeader header;
  const uint8_t* stream = nullptr;  // points into the caller's buffer
  std::size_t stream_available = 0;  // ≤ header.stream_size
  bool truncated = false;            // stream_available < header.stream_size: the checksum was not verified
  std::size_t trailing_bytes = 0;    // bytes after the stream, ignored
  std::size_t header_size = 0;       // where the stream starts
};

// Parses and checks a container held in [data, data + size). `name` is used in messages.
// kUnknownFormat (no magic), kNewerVersion, kTruncated (cut inside the header),
// kCorruptStream (a checksum mismatch or a field no encoder writes).
Result<ContainerView> readContainer(const uint8_t* data, std::size_t size, const std::string& name = "stream");

}  // namespace surfelwave
