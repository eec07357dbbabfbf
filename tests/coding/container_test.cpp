#include "coding/container.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cstring>

#include "util/crc32.h"

namespace surfelwave {
namespace {

ContainerHeader sixChannelHeader() {
  ContainerHeader h;
  h.surfel_count = 134345;
  h.level = 7;
  h.layout = kLayoutGeometry | kLayoutColor;
  h.center = Eigen::Vector3f(0.25f, -1.5f, 3.0f);
  h.scale = 2.75f;
  h.color_weight = 0.5f;
  h.klt_mean = {0.1f, -0.2f, 0.3f, 0.4f, 0.5f, -0.6f};
  for (int k = 0; k < 36; ++k) h.klt_basis.push_back(int16_t(k * 900 - 16000));
  return h;
}

std::vector<uint8_t> someStream() {
  std::vector<uint8_t> s(300);
  for (std::size_t i = 0; i < s.size(); ++i) s[i] = uint8_t(i * 37 + 11);
  return s;
}

TEST(Crc32, MatchesTheStandardCheckValue) {
  const char* check = "123456789";
  EXPECT_EQ(crc32(reinterpret_cast<const uint8_t*>(check), 9), 0xCBF43926u);
  EXPECT_EQ(crc32(nullptr, 0), 0u);
  // Incremental use gives the same value.
  const uint32_t first = crc32(reinterpret_cast<const uint8_t*>(check), 4);
  EXPECT_EQ(crc32(reinterpret_cast<const uint8_t*>(check) + 4, 5, first), 0xCBF43926u);
}

TEST(Container, RoundTripKeepsEveryField) {
  const ContainerHeader h = sixChannelHeader();
  const std::vector<uint8_t> stream = someStream();
  const std::vector<uint8_t> file = writeContainer(h, stream.data(), stream.size());
  ASSERT_EQ(file.size(), containerHeaderSize(6) + stream.size());
  EXPECT_EQ(containerHeaderSize(6), 144u);
  EXPECT_EQ(containerHeaderSize(3), 78u);
  Result<ContainerView> view = readContainer(file.data(), file.size());
  ASSERT_TRUE(view.ok()) << view.status().toString();
  const ContainerHeader& r = view->header;
  EXPECT_EQ(r.major, 1);
  EXPECT_EQ(r.minor, 1);
  EXPECT_EQ(r.flags, h.flags);
  EXPECT_EQ(r.surfel_count, h.surfel_count);
  EXPECT_EQ(r.level, h.level);
  EXPECT_EQ(r.channels(), 6);
  EXPECT_EQ(r.center, h.center);
  EXPECT_EQ(r.scale, h.scale);
  EXPECT_EQ(r.color_weight, h.color_weight);
  EXPECT_EQ(r.klt_mean, h.klt_mean);
  EXPECT_EQ(r.klt_basis, h.klt_basis);
  EXPECT_EQ(r.stream_size, stream.size());
  EXPECT_EQ(r.stream_crc, crc32(stream.data(), stream.size()));
  EXPECT_FALSE(view->truncated);
  EXPECT_EQ(view->trailing_bytes, 0u);
  ASSERT_EQ(view->stream_available, stream.size());
  EXPECT_EQ(std::memcmp(view->stream, stream.data(), stream.size()), 0);
  EXPECT_DOUBLE_EQ(r.kltBasis()(0, 1), std::ldexp(900.0 - 16000.0, -14));
}

// Version 2.0: geometry alone (or with colour in a stream of its own) in a compact header, each
// basis the rotation of a quantised quaternion, the geometry's mean in the center.
ContainerHeader geometryHeader(uint32_t surfels) {
  ContainerHeader h;
  h.surfel_count = surfels;
  h.level = 6;
  h.layout = kLayoutGeometry;
  h.flags = kFlagTrimMask | kFlagRefine;
  h.center = Eigen::Vector3f(0.25f, -1.5f, 3.0f);
  h.scale = 2.75f;
  const Eigen::Matrix3d rotation =
      (Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, -3).normalized())).toRotationMatrix();
  h.geometry_rotation = quantiseRotation(rotation);
  const std::array<int16_t, 9> basis = rotationBasis(h.geometry_rotation);
  h.klt_mean.assign(3, 0.0f);
  h.klt_basis.assign(basis.begin(), basis.end());
  return h;
}

TEST(Container, Version2HoldsRotationsInACompactHeader) {
  const std::vector<uint8_t> stream = someStream();
  for (uint32_t surfels : {100u, 34834u, 1280000u}) {
    const ContainerHeader h = geometryHeader(surfels);
    const std::vector<uint8_t> file = writeContainer(h, stream.data(), stream.size());
    const std::size_t count_bytes = surfels < 128 ? 1 : surfels < 16384 ? 2 : surfels < 2097152 ? 3 : 4;
    ASSERT_EQ(containerHeaderSize(h), 44 + count_bytes) << surfels;  // 47 for the bunny, against 78 in 1.x
    ASSERT_EQ(file.size(), containerHeaderSize(h) + stream.size());
    EXPECT_EQ(file[4], 2);
    EXPECT_EQ(file[5], 0);
    Result<ContainerView> view = readContainer(file.data(), file.size());
    ASSERT_TRUE(view.ok()) << view.status().toString();
    const ContainerHeader& r = view->header;
    EXPECT_EQ(view->header_size, containerHeaderSize(h));
    EXPECT_EQ(r.major, 2);
    EXPECT_EQ(r.surfel_count, surfels);
    EXPECT_EQ(r.level, h.level);
    EXPECT_EQ(r.flags, h.flags);
    EXPECT_EQ(r.center, h.center);
    EXPECT_EQ(r.scale, h.scale);
    EXPECT_EQ(r.color_weight, 1.0f);
    EXPECT_EQ(r.geometry_rotation, h.geometry_rotation);
    EXPECT_EQ(r.klt_mean, h.klt_mean);
    EXPECT_EQ(r.klt_basis, h.klt_basis);
    EXPECT_EQ(std::memcmp(view->stream, stream.data(), stream.size()), 0);
  }
  // The stored basis is the rotation to the quantisation (2^-15 per quaternion part, 2^-14 per
  // entry), a proper rotation.
  const Eigen::Matrix3d rotation =
      (Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, -3).normalized())).toRotationMatrix();
  const Eigen::MatrixXd basis = geometryHeader(100).kltBasis();
  EXPECT_LT((basis - rotation).cwiseAbs().maxCoeff(), 2e-4);
  EXPECT_LT((basis.transpose() * basis - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 3e-4);
  EXPECT_NEAR(basis.determinant(), 1.0, 3e-4);
  EXPECT_EQ(rotationBasis({0, 0, 0}), (std::array<int16_t, 9>{16384, 0, 0, 0, 16384, 0, 0, 0, 16384}));
  EXPECT_EQ(quantiseRotation(Eigen::Matrix3d::Identity()), (std::array<int16_t, 3>{0, 0, 0}));
  // q and −q are one rotation: the quaternion is stored with w ≥ 0.
  const Eigen::Matrix3d half_turn = Eigen::AngleAxisd(3.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  EXPECT_GT(quantiseRotation(half_turn)[2], 0);
}

TEST(Container, Version2SplitColourKeepsTheColourMeanRotationAndStreamLengths) {
  const std::vector<uint8_t> stream = someStream();
  ContainerHeader h = geometryHeader(3000);
  h.layout = kLayoutGeometry | kLayoutColor;
  h.flags = kFlagSplitColor | kFlagLocalFrames;
  h.color_rotation = quantiseRotation(Eigen::AngleAxisd(-0.4, Eigen::Vector3d::UnitY()).toRotationMatrix());
  h.klt_mean = {0.0f, 0.0f, 0.0f, 0.4f, 0.5f, -0.6f};
  h.klt_basis.assign(36, 0);
  const std::array<int16_t, 9> g = rotationBasis(h.geometry_rotation), c = rotationBasis(h.color_rotation);
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) {
      h.klt_basis[std::size_t(r * 6 + k)] = g[std::size_t(r * 3 + k)];
      h.klt_basis[std::size_t((r + 3) * 6 + k + 3)] = c[std::size_t(r * 3 + k)];
    }
  h.color_share = 40000;
  h.color_level = 8;
  h.geometry_stream_bytes = 250;
  h.color_stream_bytes = 123456;
  const std::vector<uint8_t> file = writeContainer(h, stream.data(), stream.size());
  EXPECT_EQ(containerHeaderSize(h), 75u);  // against 155 in 1.2
  ASSERT_EQ(file.size(), 75u + stream.size());
  Result<ContainerView> view = readContainer(file.data(), file.size());
  ASSERT_TRUE(view.ok()) << view.status().toString();
  const ContainerHeader& r = view->header;
  EXPECT_EQ(r.flags, h.flags);
  EXPECT_EQ(r.channels(), 6);
  EXPECT_EQ(r.klt_mean, h.klt_mean);
  EXPECT_EQ(r.klt_basis, h.klt_basis);
  EXPECT_EQ(r.color_rotation, h.color_rotation);
  EXPECT_EQ(r.color_share, 40000);
  EXPECT_EQ(r.color_level, 8);
  EXPECT_EQ(r.geometry_stream_bytes, 250u);
  EXPECT_EQ(r.color_stream_bytes, 123456u);
  // The joint x, y, z, r, g, b basis is not a rotation per three channels: written as 1.x.
  const std::vector<uint8_t> joint = writeContainer(sixChannelHeader(), stream.data(), stream.size());
  EXPECT_EQ(joint[4], 1);
}

TEST(Container, Version2PrefixesAndFlippedBitsAreCleanErrors) {
  const std::vector<uint8_t> stream = someStream();
  const ContainerHeader h = geometryHeader(34834);
  const std::vector<uint8_t> file = writeContainer(h, stream.data(), stream.size());
  const std::size_t header_size = containerHeaderSize(h);
  for (std::size_t cut = 1; cut < file.size(); ++cut) {
    std::vector<uint8_t> prefix(file.begin(), file.begin() + std::ptrdiff_t(cut));  // exact size: ASan sees over-reads
    Result<ContainerView> view = readContainer(prefix.data(), prefix.size(), "cut.sfw");
    if (cut < header_size) {
      ASSERT_FALSE(view.ok()) << cut;
      EXPECT_EQ(view.status().code(), ErrorCode::kTruncated) << cut;
    } else {
      ASSERT_TRUE(view.ok()) << cut << " " << view.status().toString();
      EXPECT_EQ(view->stream_available, cut - header_size);
    }
  }
  for (std::size_t byte = 0; byte < header_size; ++byte)
    for (int bit = 0; bit < 8; ++bit) {
      std::vector<uint8_t> bad = file;
      bad[byte] ^= uint8_t(1u << bit);
      Result<ContainerView> view = readContainer(bad.data(), bad.size());
      ASSERT_FALSE(view.ok() && !view->truncated) << byte << ":" << bit;
    }
  // A surfel count whose LEB128 runs into the tail is refused, checksums valid.
  std::vector<uint8_t> runaway(file.begin(), file.begin() + std::ptrdiff_t(header_size - 4));
  for (std::size_t k = 10; k < runaway.size(); ++k) runaway[k] = 0xFF;
  const uint32_t crc = crc32(runaway.data(), runaway.size());
  for (int k = 0; k < 4; ++k) runaway.push_back(uint8_t(crc >> (8 * k)));
  Result<ContainerView> refused = readContainer(runaway.data(), runaway.size());
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), ErrorCode::kCorruptStream);
  EXPECT_NE(refused.status().message().find("malformed surfel count"), std::string::npos) << refused.status().message();
}

TEST(Container, EveryPrefixIsACleanErrorInsideTheHeaderAndATruncatedViewAfter) {
  const std::vector<uint8_t> stream = someStream();
  const std::vector<uint8_t> file = writeContainer(sixChannelHeader(), stream.data(), stream.size());
  const std::size_t header_size = containerHeaderSize(6);
  for (std::size_t cut = 0; cut < file.size(); ++cut) {
    std::vector<uint8_t> prefix(file.begin(), file.begin() + std::ptrdiff_t(cut));  // exact size: ASan sees over-reads
    Result<ContainerView> view = readContainer(prefix.data(), prefix.size(), "cut.sfw");
    if (cut == 0) {
      ASSERT_FALSE(view.ok());
      EXPECT_EQ(view.status().code(), ErrorCode::kEmptyFile);
    } else if (cut < header_size) {
      ASSERT_FALSE(view.ok()) << cut;
      EXPECT_EQ(view.status().code(), ErrorCode::kTruncated) << cut;
      EXPECT_NE(view.status().message().find("cut.sfw"), std::string::npos);
    } else {
      ASSERT_TRUE(view.ok()) << cut << " " << view.status().toString();
      EXPECT_TRUE(view->truncated);
      EXPECT_EQ(view->stream_available, cut - header_size);
    }
  }
}

TEST(Container, FlippedBitsAreCaughtByTheChecksums) {
  const std::vector<uint8_t> stream = someStream();
  const std::vector<uint8_t> file = writeContainer(sixChannelHeader(), stream.data(), stream.size());
  for (std::size_t byte = 0; byte < file.size(); ++byte) {
    for (int bit = 0; bit < 8; ++bit) {
      std::vector<uint8_t> bad = file;
      bad[byte] ^= uint8_t(1u << bit);
      Result<ContainerView> view = readContainer(bad.data(), bad.size());
      // The header size field can grow past the file (then it reads as a cut header) or shrink
      // (then the checksum sits elsewhere); every other flip is a magic, version or checksum error.
      ASSERT_FALSE(view.ok() && !view->truncated) << byte << ":" << bit;
      if (!view.ok()) {
        const ErrorCode code = view.status().code();
        EXPECT_TRUE(code == ErrorCode::kUnknownFormat || code == ErrorCode::kNewerVersion ||
                    code == ErrorCode::kCorruptStream || code == ErrorCode::kTruncated)
            << byte << ":" << bit << " " << view.status().toString();
      }
    }
  }
}

TEST(Container, SplitColourFilesAreVersion1_2AndKeepTheirStreamLengths) {
  const std::vector<uint8_t> stream = someStream();
  ContainerHeader h = sixChannelHeader();
  h.major = 1;  // as read from a version-1 file: written as 1.x
  h.flags = kFlagSplitColor | kFlagLocalFrames;
  h.color_share = 40000;
  h.color_level = 8;
  h.geometry_stream_bytes = 250;
  h.color_stream_bytes = 123456;  // a budget may cut either stream
  const std::vector<uint8_t> file = writeContainer(h, stream.data(), stream.size());
  EXPECT_EQ(containerHeaderSize(6, true), 155u);
  ASSERT_EQ(file.size(), 155u + stream.size());
  EXPECT_EQ(file[5], 2);  // minor version
  Result<ContainerView> view = readContainer(file.data(), file.size());
  ASSERT_TRUE(view.ok()) << view.status().toString();
  EXPECT_EQ(view->header.minor, 2);
  EXPECT_EQ(view->header.flags, h.flags);
  EXPECT_EQ(view->header.color_share, 40000);
  EXPECT_EQ(view->header.color_level, 8);
  EXPECT_EQ(view->header.geometry_stream_bytes, 250u);
  EXPECT_EQ(view->header.color_stream_bytes, 123456u);
  EXPECT_EQ(view->header.klt_basis, h.klt_basis);
  EXPECT_EQ(view->stream_available, stream.size());
  // The colour grid is never coarser than the geometry's.
  h.color_level = 6;
  const std::vector<uint8_t> coarse = writeContainer(h, stream.data(), stream.size());
  EXPECT_EQ(readContainer(coarse.data(), coarse.size()).status().code(), ErrorCode::kCorruptStream);
  h.color_level = 8;
  // Split streams need both geometry and colour channels.
  h.layout = kLayoutGeometry;
  h.klt_mean.resize(3);
  h.klt_basis.resize(9);
  const std::vector<uint8_t> bad = writeContainer(h, stream.data(), stream.size());
  Result<ContainerView> refused = readContainer(bad.data(), bad.size());
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), ErrorCode::kCorruptStream);
}

TEST(Container, TheTrimFlagIsKeptAndUnknownFlagsAreRefused) {
  const std::vector<uint8_t> stream = someStream();
  ContainerHeader h = sixChannelHeader();
  h.flags = kFlagTrimMask;
  const std::vector<uint8_t> file = writeContainer(h, stream.data(), stream.size());
  Result<ContainerView> view = readContainer(file.data(), file.size());
  ASSERT_TRUE(view.ok()) << view.status().toString();
  EXPECT_EQ(view->header.flags, kFlagTrimMask);
  EXPECT_EQ(file[5], 6);  // 1.6 changed how every mask is coded
  // The snap and outlier masks came with versions 1.3 and 1.4; a file with them is 1.6 too.
  for (const uint8_t flag : {uint8_t(kFlagSnapMask), uint8_t(kFlagOutlierMask)}) {
    h.flags = uint8_t(kFlagTrimMask | flag);
    const std::vector<uint8_t> masked = writeContainer(h, stream.data(), stream.size());
    EXPECT_EQ(masked[5], 6) << "flag " << int(flag);
    view = readContainer(masked.data(), masked.size());
    ASSERT_TRUE(view.ok()) << view.status().toString();
    EXPECT_EQ(view->header.flags, kFlagTrimMask | flag);
  }
  // Bit 7, the refinement hint, came with 1.8; a file of an older version with it is refused.
  h.flags = kFlagRefine;
  const std::vector<uint8_t> hinted = writeContainer(h, stream.data(), stream.size());
  EXPECT_EQ(hinted[5], 8);
  view = readContainer(hinted.data(), hinted.size());
  ASSERT_TRUE(view.ok()) << view.status().toString();
  EXPECT_EQ(view->header.flags, kFlagRefine);
  h.minor = 7;
  const std::vector<uint8_t> unknown = writeContainer(h, stream.data(), stream.size());
  EXPECT_EQ(unknown[5], 7);
  Result<ContainerView> refused = readContainer(unknown.data(), unknown.size(), "f.sfw");
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), ErrorCode::kCorruptStream);
  EXPECT_NE(refused.status().message().find("unknown header flags 128"), std::string::npos) << refused.status().message();
}

TEST(Container, DeferredMasksAreVersion1_6AndNeedAMask) {
  const std::vector<uint8_t> stream = someStream();
  ContainerHeader h = sixChannelHeader();
  h.flags = kFlagOutlierMask | kFlagDeferredMasks;
  const std::vector<uint8_t> file = writeContainer(h, stream.data(), stream.size());
  EXPECT_EQ(file[5], 6);  // deferred masks came with version 1.5; every mask is 1.6's since
  ContainerHeader older = h;
  older.minor = 5;  // a writer asked for an older version (as a test writes legacy files) keeps it
  EXPECT_EQ(writeContainer(older, stream.data(), stream.size())[5], 5);
  Result<ContainerView> view = readContainer(file.data(), file.size());
  ASSERT_TRUE(view.ok()) << view.status().toString();
  EXPECT_EQ(view->header.flags, kFlagOutlierMask | kFlagDeferredMasks);
  h.flags = kFlagDeferredMasks;  // nothing to defer
  const std::vector<uint8_t> alone = writeContainer(h, stream.data(), stream.size());
  Result<ContainerView> refused = readContainer(alone.data(), alone.size(), "f.sfw");
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), ErrorCode::kCorruptStream);
  EXPECT_NE(refused.status().message().find("deferred masks without a hole, snap or outlier mask to defer"), std::string::npos)
      << refused.status().message();
}

TEST(Container, ADeferredHoleMaskIsVersion1_7AndNeedsDeferral) {
  const std::vector<uint8_t> stream = someStream();
  ContainerHeader h = sixChannelHeader();
  // With a hole mask at the stream's start (which it replaces) or alone.
  for (const uint8_t flags : {uint8_t(kFlagTrimMask | kFlagDeferredMasks | kFlagDeferredTrimMask),
                              uint8_t(kFlagDeferredMasks | kFlagDeferredTrimMask)}) {
    h.flags = flags;
    const std::vector<uint8_t> file = writeContainer(h, stream.data(), stream.size());
    EXPECT_EQ(file[5], 7);
    Result<ContainerView> view = readContainer(file.data(), file.size());
    ASSERT_TRUE(view.ok()) << view.status().toString();
    EXPECT_EQ(view->header.flags, flags);
  }
  for (const uint8_t flags : {uint8_t(kFlagDeferredTrimMask), uint8_t(kFlagTrimMask | kFlagDeferredTrimMask),
                              uint8_t(kFlagTrimMask | kFlagSnapMask | kFlagDeferredTrimMask)}) {
    h.flags = flags;
    const std::vector<uint8_t> bad = writeContainer(h, stream.data(), stream.size());
    Result<ContainerView> refused = readContainer(bad.data(), bad.size(), "f.sfw");
    ASSERT_FALSE(refused.ok()) << "flags " << int(flags);
    EXPECT_EQ(refused.status().code(), ErrorCode::kCorruptStream);
    EXPECT_NE(refused.status().message().find("a deferred hole mask without deferred masks"), std::string::npos)
        << refused.status().message();
  }
}

TEST(Container, ANewerMajorVersionIsRefusedAndANewerMinorIsRead) {
  const std::vector<uint8_t> stream = someStream();
  std::vector<uint8_t> file = writeContainer(sixChannelHeader(), stream.data(), stream.size());
  std::vector<uint8_t> major = file;
  major[4] = 3;
  Result<ContainerView> refused = readContainer(major.data(), major.size(), "new.sfw");
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), ErrorCode::kNewerVersion);
  EXPECT_NE(refused.status().message().find("version 3.1"), std::string::npos) << refused.status().message();

  // Version 1.2 with 8 extra header bytes before the checksums: the known fields still read.
  const std::size_t h = containerHeaderSize(6);
  std::vector<uint8_t> minor(file.begin(), file.begin() + std::ptrdiff_t(h - 12));
  for (int k = 0; k < 8; ++k) minor.push_back(uint8_t(0xA0 + k));
  minor.insert(minor.end(), file.begin() + std::ptrdiff_t(h - 12), file.begin() + std::ptrdiff_t(h - 4));
  minor[5] = 2;
  minor[6] = uint8_t(h + 8);
  minor[7] = 0;
  const uint32_t crc = crc32(minor.data(), minor.size());
  for (int k = 0; k < 4; ++k) minor.push_back(uint8_t(crc >> (8 * k)));
  minor.insert(minor.end(), stream.begin(), stream.end());
  Result<ContainerView> read = readContainer(minor.data(), minor.size());
  ASSERT_TRUE(read.ok()) << read.status().toString();
  EXPECT_EQ(read->header.minor, 2);
  EXPECT_EQ(read->header.klt_basis, sixChannelHeader().klt_basis);
  EXPECT_EQ(read->stream_available, stream.size());
  EXPECT_FALSE(read->truncated);
}

TEST(Container, RejectsWhatNoEncoderWrites) {
  EXPECT_EQ(readContainer(reinterpret_cast<const uint8_t*>("PLY\n"), 4).status().code(), ErrorCode::kUnknownFormat);
  ContainerHeader h = sixChannelHeader();
  h.scale = -1.0f;
  const std::vector<uint8_t> stream = someStream();
  std::vector<uint8_t> file = writeContainer(h, stream.data(), stream.size());
  EXPECT_EQ(readContainer(file.data(), file.size()).status().code(), ErrorCode::kCorruptStream);
  h = sixChannelHeader();
  h.level = 11;
  file = writeContainer(h, stream.data(), stream.size());
  EXPECT_EQ(readContainer(file.data(), file.size()).status().code(), ErrorCode::kCorruptStream);
  // Bytes after the stream are counted and ignored.
  file = writeContainer(sixChannelHeader(), stream.data(), stream.size());
  file.push_back(0);
  Result<ContainerView> view = readContainer(file.data(), file.size());
  ASSERT_TRUE(view.ok());
  EXPECT_EQ(view->trailing_bytes, 1u);
}

}  // namespace
}  // namespace surfelwave
