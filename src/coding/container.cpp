#include "coding/container.h"

#include <Eigen/Geometry>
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

void appendVarint(std::vector<uint8_t>& out, uint32_t v) {
  for (; v > 0x7F; v >>= 7) out.push_back(uint8_t(v | 0x80));
  out.push_back(uint8_t(v));
}

std::size_t varintLength(uint32_t v) {
  std::size_t n = 1;
  for (; v > 0x7F; v >>= 7) ++n;
  return n;
}

// Version 2.0's fixed part: magic, major, minor, header size (one byte), level, layout, flags.
constexpr std::size_t kCompactPrefix = 10;
// Its fields after the surfel count: center, scale, geometry rotation; with split colour the
// colour's mean and rotation, share, level and the two stream lengths; then the three u32 of the
// tail (stream size, stream and header checksums).
constexpr std::size_t kCompactGeometryFields = 12 + 4 + 6;
constexpr std::size_t kCompactSplitFields = 12 + 6 + 2 + 1 + 4 + 4;
constexpr std::size_t kTailBytes = 12;

std::size_t compactHeaderSize(uint32_t surfel_count, bool split) {
  return kCompactPrefix + varintLength(surfel_count) + kCompactGeometryFields + (split ? kCompactSplitFields : 0) +
         kTailBytes;
}

// The split-colour fields both versions share: share, colour level, the two stream lengths.
void putSplitFields(std::vector<uint8_t>& out, const ContainerHeader& header) {
  appendU16(out, header.color_share);
  out.push_back(header.color_level);
  appendU32(out, header.geometry_stream_bytes);
  appendU32(out, header.color_stream_bytes);
}

// The tail: stream size, stream checksum and the checksum of everything before it.
void putTail(std::vector<uint8_t>& out, const ContainerHeader& header) {
  appendU32(out, header.stream_size);
  appendU32(out, header.stream_crc);
  appendU32(out, crc32(out.data(), out.size()));
}

void putRotation(std::vector<uint8_t>& out, const std::array<int16_t, 3>& q) {
  for (int16_t v : q) appendU16(out, uint16_t(v));
}

// The version-2.0 header of `header` (stream_size and stream_crc filled in).
std::vector<uint8_t> compactHeader(const ContainerHeader& header) {
  const bool split = (header.flags & kFlagSplitColor) != 0;
  const std::size_t header_size = compactHeaderSize(header.surfel_count, split);
  std::vector<uint8_t> out(kMagic, kMagic + 4);
  out.push_back(2);
  out.push_back(0);
  out.push_back(uint8_t(header_size));
  out.push_back(header.level);
  out.push_back(header.layout);
  out.push_back(header.flags);
  appendVarint(out, header.surfel_count);
  for (int k = 0; k < 3; ++k) putF32(out, header.center[k]);
  putF32(out, header.scale);
  putRotation(out, header.geometry_rotation);
  if (split) {
    for (int k = 3; k < 6; ++k) putF32(out, header.klt_mean[std::size_t(k)]);
    putRotation(out, header.color_rotation);
    putSplitFields(out, header);
  }
  putTail(out, header);
  assert(out.size() == header_size);
  return out;
}

// The stream after a checked header of `header_size` bytes: its tail, the bytes present, the checksum.
Result<ContainerView> finishView(const uint8_t* data, std::size_t size, const std::string& name,
                                 std::size_t header_size, ContainerView& view) {
  ContainerHeader& h = view.header;
  FieldReader tail{data + header_size - kTailBytes};
  h.stream_size = tail.u32();
  h.stream_crc = tail.u32();
  view.header_size = header_size;
  view.stream = data + header_size;
  const std::size_t present = size - header_size;
  view.stream_available = std::min<std::size_t>(present, h.stream_size);
  view.trailing_bytes = present - view.stream_available;
  view.truncated = view.stream_available < h.stream_size;
  if (!view.truncated && crc32(view.stream, view.stream_available) != h.stream_crc)
    return corrupt(name, header_size, "coefficient stream checksum mismatch");
  return std::move(view);
}

Status checkLayoutAndFlags(const ContainerHeader& h, const std::string& name, std::size_t level_at, std::size_t layout_at,
                           std::size_t flags_at, uint8_t known_flags) {
  if (h.level > kMaxLevel)
    return corrupt(name, level_at, "grid level " + std::to_string(h.level) + " exceeds " + std::to_string(kMaxLevel));
  if ((h.layout & ~(kLayoutGeometry | kLayoutColor)) != 0 || h.layout == 0)
    return corrupt(name, layout_at, "unknown channel layout " + std::to_string(h.layout));
  if ((h.flags & ~known_flags) != 0) return corrupt(name, flags_at, "unknown header flags " + std::to_string(h.flags));
  if ((h.flags & kFlagDeferredMasks) && !(h.flags & (kFlagSnapMask | kFlagOutlierMask | kFlagDeferredTrimMask)))
    return corrupt(name, flags_at, "deferred masks without a hole, snap or outlier mask to defer");
  if ((h.flags & kFlagDeferredTrimMask) && !(h.flags & kFlagDeferredMasks))
    return corrupt(name, flags_at, "a deferred hole mask without deferred masks");
  if ((h.flags & kFlagSplitColor) && h.layout != (kLayoutGeometry | kLayoutColor))
    return corrupt(name, flags_at, "split colour streams without both geometry and colour channels");
  return Status();
}

// A version-2.0 file (the magic and major checked).
Result<ContainerView> readCompact(const uint8_t* data, std::size_t size, const std::string& name) {
  ContainerView view;
  ContainerHeader& h = view.header;
  h.major = 2;
  h.minor = data[5];
  const std::size_t header_size = data[6];
  const std::size_t least = compactHeaderSize(0, false);
  if (header_size < least) return corrupt(name, 6, "header size " + std::to_string(header_size) + " is too small");
  if (size < header_size)
    return Status(ErrorCode::kTruncated, name + ": cut inside the header (" + std::to_string(size) + " of " +
                                             std::to_string(header_size) + " header bytes)");
  const uint32_t stored_header_crc = FieldReader{data + header_size - 4}.u32();
  if (crc32(data, header_size - 4) != stored_header_crc) return corrupt(name, header_size - 4, "header checksum mismatch");
  h.level = data[7];
  h.layout = data[8];
  h.flags = data[9];
  constexpr uint8_t kAllFlags = 0xFF;
  if (Status s = checkLayoutAndFlags(h, name, 7, 8, 9, kAllFlags); !s.ok()) return s;
  if (!h.compact()) return corrupt(name, 8, "joint geometry and colour channels in a version 2 header (written as 1.x)");
  const bool split = (h.flags & kFlagSplitColor) != 0;
  // The surfel count: LEB128, at most 5 bytes, inside the header before its tail.
  std::size_t at = kCompactPrefix;
  uint64_t count = 0;
  for (int shift = 0;; shift += 7) {
    if (shift > 28 || at >= header_size - kTailBytes) return corrupt(name, kCompactPrefix, "malformed surfel count");
    const uint8_t b = data[at++];
    count |= uint64_t(b & 0x7F) << shift;
    if (!(b & 0x80)) break;
  }
  if (count > UINT32_MAX) return corrupt(name, kCompactPrefix, "malformed surfel count");
  h.surfel_count = uint32_t(count);
  // Fields a newer minor version appends sit between the known ones and the tail; skip them.
  if (header_size < compactHeaderSize(h.surfel_count, split))
    return corrupt(name, 6, "header size " + std::to_string(header_size) + " is too small for its fields");
  FieldReader in{data + at};
  for (int k = 0; k < 3; ++k) h.center[k] = in.f32();
  h.scale = in.f32();
  h.color_weight = 1.0f;
  for (int16_t& v : h.geometry_rotation) v = int16_t(in.u16());
  h.klt_mean.assign(std::size_t(h.channels()), 0.0f);
  if (split) {
    for (int k = 3; k < 6; ++k) h.klt_mean[std::size_t(k)] = in.f32();
    for (int16_t& v : h.color_rotation) v = int16_t(in.u16());
    h.color_share = in.u16();
    h.color_level = in.u8();
    if (h.color_level < h.level || h.color_level > kMaxLevel)
      return corrupt(name, std::size_t(in.p - data) - 1, "colour grid level " + std::to_string(h.color_level) +
                                                              " outside " + std::to_string(h.level) + ".." +
                                                              std::to_string(kMaxLevel));
    h.geometry_stream_bytes = in.u32();
    h.color_stream_bytes = in.u32();
  }
  h.klt_basis = compactBasis(h.geometry_rotation, split, h.color_rotation);
  if (!h.center.allFinite() || !std::isfinite(h.scale) || !(h.scale > 0))
    return corrupt(name, at, "non-finite or non-positive placement");
  for (float m : h.klt_mean)
    if (!std::isfinite(m)) return corrupt(name, at + kCompactGeometryFields, "non-finite channel mean");
  return finishView(data, size, name, header_size, view);
}

}  // namespace

std::array<int16_t, 3> quantiseRotation(const Eigen::Matrix3d& basis) {
  Eigen::Quaterniond q(basis);
  q.normalize();
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();
  std::array<int16_t, 3> out{};
  const double v[3] = {q.x(), q.y(), q.z()};
  for (int k = 0; k < 3; ++k) out[std::size_t(k)] = int16_t(std::clamp(std::lround(v[k] * 32767.0), -32767L, 32767L));
  return out;
}

std::array<int16_t, 9> rotationBasis(const std::array<int16_t, 3>& rotation) {
  const double x = rotation[0] / 32767.0, y = rotation[1] / 32767.0, z = rotation[2] / 32767.0;
  const double w = std::sqrt(std::max(0.0, 1.0 - (x * x + y * y + z * z)));
  const double s = 2.0 / (x * x + y * y + z * z + w * w);
  const double r[9] = {1.0 - s * (y * y + z * z), s * (x * y - z * w),       s * (x * z + y * w),
                       s * (x * y + z * w),       1.0 - s * (x * x + z * z), s * (y * z - x * w),
                       s * (x * z - y * w),       s * (y * z + x * w),       1.0 - s * (x * x + y * y)};
  std::array<int16_t, 9> out{};
  for (int k = 0; k < 9; ++k) out[std::size_t(k)] = int16_t(std::clamp(std::lround(r[k] * 16384.0), -32767L, 32767L));
  return out;
}

std::vector<int16_t> compactBasis(const std::array<int16_t, 3>& geometry_rotation, bool split,
                                  const std::array<int16_t, 3>& color_rotation) {
  const int c = split ? 6 : 3;
  std::vector<int16_t> basis(std::size_t(c * c), 0);
  auto placeBlock = [&](int first, const std::array<int16_t, 3>& rotation) {
    const std::array<int16_t, 9> block = rotationBasis(rotation);
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k) basis[std::size_t((first + r) * c + first + k)] = block[std::size_t(r * 3 + k)];
  };
  placeBlock(0, geometry_rotation);
  if (split) placeBlock(3, color_rotation);
  return basis;
}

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

std::size_t containerHeaderSize(const ContainerHeader& header) {
  const bool split = (header.flags & kFlagSplitColor) != 0;
  return header.compact() ? compactHeaderSize(header.surfel_count, split) : containerHeaderSize(header.channels(), split);
}

std::vector<uint8_t> writeContainer(ContainerHeader header, const uint8_t* stream, std::size_t stream_size) {
  const int c = header.channels();
  assert(c > 0 && header.klt_mean.size() == std::size_t(c) && header.klt_basis.size() == std::size_t(c * c));
  header.stream_size = uint32_t(stream_size);
  header.stream_crc = crc32(stream, stream_size);
  if (header.compact()) {
    std::vector<uint8_t> out = compactHeader(header);
    out.insert(out.end(), stream, stream + stream_size);
    return out;
  }
  header.major = 1;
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
  if (split) putSplitFields(out, header);
  putTail(out, header);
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
                                                std::to_string(h.minor) + "; this build reads versions 1.x to " +
                                                std::to_string(kFormatMajor) + ".x");
  if (h.major < 1) return corrupt(name, 4, "format version 0 does not exist");
  if (h.major == 2) return readCompact(data, size, name);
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
  const uint8_t known_flags = uint8_t(kFlagTrimMask | kFlagLocalFrames | kFlagSplitColor | kFlagSnapMask | kFlagOutlierMask |
                                      kFlagDeferredMasks | kFlagDeferredTrimMask | (h.minor >= 8 ? kFlagRefine : 0));
  if (Status s = checkLayoutAndFlags(h, name, 12, 14, 15, known_flags); !s.ok()) return s;
  if (channels != h.channels())
    return corrupt(name, 13, std::to_string(channels) + " channels do not match the layout");
  const bool split = (h.flags & kFlagSplitColor) != 0;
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
  return finishView(data, size, name, header_size, view);
}

}  // namespace surfelwave
