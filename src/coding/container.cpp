#include "coding/container.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstring>

#include "util/crc32.h"
#include "util/little_endian.h"

namespace surfelwave {
namespace {

constexpr uint8_t kMagic[4] = {0x89, 'S', 'F', 'W'};
constexpr std::size_t kFixedPrefix = 8;  // magic, major, minor, header size

void putF32(std::vector<uint8_t>& out, float f) {
  uint32_t v;
  std::memcpy(&v, &f, 4);
  appendU32(out, v);
}

// Reads little-endian fields from a buffer whose length was checked beforehand.
struct FieldReader {
  const uint8_t* p;
  uint8_t u8() { return *p++; }
  uint16_t u16() {
    const uint16_t v = loadU16(p);
    p += 2;
    return v;
  }
  uint32_t u32() {
    const uint32_t v = loadU32(p);
    p += 4;
    return v;
  }
  float f32() {
    const uint32_t v = u32();
    float f;
    std::memcpy(&f, &v, 4);
    return f;
  }
};

Status corrupt(const std::string& name, std::size_t offset, const std::string& what) {
  return Status(ErrorCode::kCorruptStream, name + ": byte " + std::to_string(offset) + ": " + what);
}

}  // namespace

Eigen::MatrixXd ContainerHeader::kltBasis() const {
  const int c = channels();
  Eigen::MatrixXd basis(c, c);
  for (int r = 0; r < c; ++r)
    for (int k = 0; k < c; ++k) basis(r, k) = std::ldexp(double(klt_basis[std::size_t(r * c + k)]), -14);
  return basis;
}

std::size_t containerHeaderSize(int channels, bool split_color) {
  return kFixedPrefix + 4 + 4 + 12 + 4 + 4 + 4 * std::size_t(channels) + 2 * std::size_t(channels * channels) +
         (split_color ? 11 : 0) + 4 + 4 + 4;
}

std::vector<uint8_t> writeContainer(ContainerHeader header, const uint8_t* stream, std::size_t stream_size) {
  const int c = header.channels();
  assert(c > 0 && header.klt_mean.size() == std::size_t(c) && header.klt_basis.size() == std::size_t(c * c));
  header.stream_size = uint32_t(stream_size);
  header.stream_crc = crc32(stream, stream_size);
  const bool split = (header.flags & kFlagSplitColor) != 0;
  const std::size_t header_size = containerHeaderSize(c, split);
  // A file is written as the oldest minor version that has its flags.
  header.minor = std::min<uint8_t>(header.minor, (header.flags & kFlagRefine) ? 8
                                                 : (header.flags & kFlagDeferredTrimMask) ? 7
                                                 : (header.flags & (kFlagTrimMask | kFlagSnapMask | kFlagOutlierMask)) ? 6
                                                 : (header.flags & kFlagDeferredMasks) ? 5
                                                 : (header.flags & kFlagOutlierMask) ? 4
                                                 : (header.flags & kFlagSnapMask)  ? 3
                                                 : split                           ? 2
                                                                                   : 1);
  std::vector<uint8_t> out(kMagic, kMagic + 4);
  out.reserve(header_size + stream_size);
  out.push_back(header.major);
  out.push_back(header.minor);
  appendU16(out, uint16_t(header_size));
  appendU32(out, header.surfel_count);
  out.push_back(header.level);
  out.push_back(uint8_t(c));
  out.push_back(header.layout);
  out.push_back(header.flags);
  for (int k = 0; k < 3; ++k) putF32(out, header.center[k]);
  putF32(out, header.scale);
  putF32(out, header.color_weight);
  for (float m : header.klt_mean) putF32(out, m);
  for (int16_t b : header.klt_basis) appendU16(out, uint16_t(b));
  if (split) {
    appendU16(out, header.color_share);
    out.push_back(header.color_level);
    appendU32(out, header.geometry_stream_bytes);
    appendU32(out, header.color_stream_bytes);
  }
  appendU32(out, header.stream_size);
  appendU32(out, header.stream_crc);
  appendU32(out, crc32(out.data(), out.size()));
  assert(out.size() == header_size);
  out.insert(out.end(), stream, stream + stream_size);
  return out;
}

Result<ContainerView> readContainer(const uint8_t* data, std::size_t size, const std::string& name) {
  const std::size_t magic_bytes = std::min<std::size_t>(size, 4);
  if (size == 0) return Status(ErrorCode::kEmptyFile, name + ": empty");
  if (std::memcmp(data, kMagic, magic_bytes) != 0)
    return Status(ErrorCode::kUnknownFormat, name + ": not a surfelwave stream (the first bytes are not \\x89SFW)");
  if (size < kFixedPrefix)
    return Status(ErrorCode::kTruncated,
                  name + ": cut inside the header after " + std::to_string(size) + " bytes");
  FieldReader in{data + 4};
  ContainerView view;
  ContainerHeader& h = view.header;
  h.major = in.u8();
  h.minor = in.u8();
  if (h.major > kFormatMajor)
    return Status(ErrorCode::kNewerVersion, name + ": written by format version " + std::to_string(h.major) + "." +
                                                std::to_string(h.minor) + "; this build reads version " +
                                                std::to_string(kFormatMajor) + ".x");
  if (h.major < 1) return corrupt(name, 4, "format version 0 does not exist");
  const std::size_t header_size = in.u16();
  if (header_size < containerHeaderSize(1)) return corrupt(name, 6, "header size " + std::to_string(header_size) + " is too small");
  if (size < header_size)
    return Status(ErrorCode::kTruncated, name + ": cut inside the header (" + std::to_string(size) + " of " +
                                             std::to_string(header_size) + " header bytes)");
  const uint32_t stored_header_crc = FieldReader{data + header_size - 4}.u32();
  if (crc32(data, header_size - 4) != stored_header_crc) return corrupt(name, header_size - 4, "header checksum mismatch");
  h.surfel_count = in.u32();
  h.level = in.u8();
  const int channels = in.u8();
  h.layout = in.u8();
  h.flags = in.u8();
  if (h.level > kMaxLevel) return corrupt(name, 12, "grid level " + std::to_string(h.level) + " exceeds " + std::to_string(kMaxLevel));
  if ((h.layout & ~(kLayoutGeometry | kLayoutColor)) != 0 || h.layout == 0)
    return corrupt(name, 14, "unknown channel layout " + std::to_string(h.layout));
  if ((h.flags & ~(kFlagTrimMask | kFlagLocalFrames | kFlagSplitColor | kFlagSnapMask | kFlagOutlierMask | kFlagDeferredMasks |
                   kFlagDeferredTrimMask | (h.minor >= 8 ? kFlagRefine : 0))) != 0)
    return corrupt(name, 15, "unknown header flags " + std::to_string(h.flags));
  if (channels != h.channels())
    return corrupt(name, 13, std::to_string(channels) + " channels do not match the layout");
  if ((h.flags & kFlagDeferredMasks) && !(h.flags & (kFlagSnapMask | kFlagOutlierMask | kFlagDeferredTrimMask)))
    return corrupt(name, 15, "deferred masks without a hole, snap or outlier mask to defer");
  if ((h.flags & kFlagDeferredTrimMask) && !(h.flags & kFlagDeferredMasks))
    return corrupt(name, 15, "a deferred hole mask without deferred masks");
  const bool split = (h.flags & kFlagSplitColor) != 0;
  if (split && h.layout != (kLayoutGeometry | kLayoutColor))
    return corrupt(name, 15, "split colour streams without both geometry and colour channels");
  // Fields a newer minor version appends sit between the known ones and the checksums; skip them.
  if (header_size < containerHeaderSize(channels, split))
    return corrupt(name, 6, "header size " + std::to_string(header_size) + " is too small for " + std::to_string(channels) + " channels");
  for (int k = 0; k < 3; ++k) h.center[k] = in.f32();
  h.scale = in.f32();
  h.color_weight = in.f32();
  h.klt_mean.resize(std::size_t(channels));
  for (float& m : h.klt_mean) m = in.f32();
  h.klt_basis.resize(std::size_t(channels * channels));
  for (int16_t& b : h.klt_basis) b = int16_t(in.u16());
  if (split) {
    h.color_share = in.u16();
    h.color_level = in.u8();
    if (h.color_level < h.level || h.color_level > kMaxLevel)
      return corrupt(name, header_size - 21, "colour grid level " + std::to_string(h.color_level) + " outside " +
                                                 std::to_string(h.level) + ".." + std::to_string(kMaxLevel));
    h.geometry_stream_bytes = in.u32();
    h.color_stream_bytes = in.u32();
  }
  if (!h.center.allFinite() || !std::isfinite(h.scale) || !(h.scale > 0) || !std::isfinite(h.color_weight) ||
      !(h.color_weight > 0))
    return corrupt(name, 16, "non-finite or non-positive placement");
  for (float m : h.klt_mean)
    if (!std::isfinite(m)) return corrupt(name, 36, "non-finite channel mean");
  FieldReader tail{data + header_size - 12};
  h.stream_size = tail.u32();
  h.stream_crc = tail.u32();

  view.stream = data + header_size;
  const std::size_t present = size - header_size;
  view.stream_available = std::min<std::size_t>(present, h.stream_size);
  view.trailing_bytes = present - view.stream_available;
  view.truncated = view.stream_available < h.stream_size;
  if (!view.truncated && crc32(view.stream, view.stream_available) != h.stream_crc)
    return corrupt(name, header_size, "coefficient stream checksum mismatch");
  return view;
}

}  // namespace surfelwave
