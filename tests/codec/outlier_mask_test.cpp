// The outlier mask (FORMAT.md §3.4): decoded vertices far off the input, flagged by the encoder
// from its own decoded file and dropped by the decoder.
#include <gtest/gtest.h>
#include <omp.h>

#include "blob_fixture.h"
#include "coding/container.h"
#include "coding/trim_mask.h"
#include "sphere/icosphere.h"
#include "surfelwave/codec.h"
#include "surfelwave/metrics.h"

namespace surfelwave {
namespace {

// The blob's geometry alone on its radial map with every 25th surfel of one half swapped with one
// of the other: grid vertices next to a swapped point are resampled from the far side, off the surface.
CompressOptions mismappedOptions() {
  CompressOptions options;
  options.bytes = 3000;
  options.color = false;
  options.level_offset = 0;
  options.area_warp = 0.0;
  options.trim_holes = false;  // else the hole mask takes a few of those vertices
  const std::size_t n = blob().size();
  options.sphere.resize(n);
  for (std::size_t i = 0; i < n; ++i) options.sphere[i] = blob().position[i].normalized();
  for (std::size_t i = 0; i < n / 2; i += 25) std::swap(options.sphere[i], options.sphere[i + n / 2]);
  return options;
}

Result<DecodedSurface> decode(const std::vector<uint8_t>& file, bool keep_outliers = false, int level = -1,
                              DecompressReport* report = nullptr) {
  DecompressOptions options;
  options.keep_outliers = keep_outliers;
  options.level = level;
  return decompress(file.data(), file.size(), options, report);
}

// D2 MSE, symmetric (the worse direction), in units of the peak squared.
double d2Mse(const SurfelSet& decoded) {
  Result<PointMetrics> m = pointMetrics(blob(), decoded);
  EXPECT_TRUE(m.ok());
  return std::max(m->ref_to_test.d2_mse, m->test_to_ref.d2_mse) / (m->peak * m->peak);
}

// The file with the outlier mask allowed and the file without it.
std::pair<Result<std::vector<uint8_t>>, Result<std::vector<uint8_t>>> withAndWithoutMask(CompressOptions options,
                                                                                        CompressReport& with,
                                                                                        CompressReport& without) {
  Result<std::vector<uint8_t>> masked = compress(blob(), options, &with);
  options.drop_outliers = false;
  return {std::move(masked), compress(blob(), options, &without)};
}

TEST(OutlierMask, TheDecoderDropsTheFlaggedVerticesAndD2Falls) {
  CompressReport with, without;
  const auto [masked, unmasked] = withAndWithoutMask(mismappedOptions(), with, without);
  ASSERT_TRUE(masked.ok() && unmasked.ok()) << masked.status().toString();
  ASSERT_GT(with.outlier_vertices, 0u);
  EXPECT_GT(with.outlier_mask_bytes, 0u);
  EXPECT_LE(32 * with.outlier_mask_bytes, 3000 - with.header_bytes);
  EXPECT_EQ(without.outlier_vertices, 0u);
  EXPECT_EQ(masked->size(), 3000u);  // the mask's bytes come out of the coefficients'
  EXPECT_EQ(unmasked->size(), 3000u);
  EXPECT_EQ((*masked)[4], 2);  // version 2.0
  EXPECT_EQ(headerFlags(*masked) & kFlagOutlierMask, kFlagOutlierMask);
  EXPECT_EQ(headerFlags(*unmasked) & kFlagOutlierMask, 0);
  EXPECT_EQ(without.level, with.level);

  DecompressReport report, kept_report;
  Result<DecodedSurface> dropped = decode(*masked, false, -1, &report);
  Result<DecodedSurface> kept = decode(*masked, true, -1, &kept_report);
  ASSERT_TRUE(dropped.ok() && kept.ok());
  const std::size_t vertices = Icosphere::vertexCount(with.level);
  EXPECT_EQ(report.outlier_vertices, with.outlier_vertices);
  EXPECT_EQ(kept_report.outlier_vertices, 0u);
  EXPECT_EQ(dropped->surfels.size(), vertices - with.outlier_vertices);
  EXPECT_EQ(kept->surfels.size(), vertices);
  for (const auto& t : dropped->mesh.triangles)
    for (uint32_t k : t) ASSERT_LT(k, dropped->mesh.vertices.size());
  // The encoder keeps the mask only where the file's D2 is lower than the same budget's without it.
  Result<DecodedSurface> plain = decode(*unmasked);
  ASSERT_TRUE(plain.ok());
  EXPECT_LT(d2Mse(dropped->surfels), d2Mse(plain->surfels));
  EXPECT_LT(d2Mse(dropped->surfels), d2Mse(kept->surfels));
}

TEST(OutlierMask, PrefixesAndOtherLevelsDecodeAndAWrongMaskLevelIsRefused) {
  CompressReport with;
  Result<std::vector<uint8_t>> file = compress(blob(), mismappedOptions(), &with);
  ASSERT_TRUE(file.ok()) << file.status().toString();
  ASSERT_GT(with.outlier_vertices, 0u);
  // The mask is deferred: it follows the first P = 4 × its size coefficient bytes (P as u32 first).
  Result<ContainerView> view = readContainer(file->data(), file->size());
  ASSERT_TRUE(view.ok());
  ASSERT_EQ(view->header.flags & (kFlagTrimMask | kFlagSnapMask | kFlagDeferredMasks), kFlagDeferredMasks);
  const uint8_t* stream = view->stream;
  const std::size_t p = std::size_t(stream[0]) | std::size_t(stream[1]) << 8 | std::size_t(stream[2]) << 16 |
                        std::size_t(stream[3]) << 24;
  ASSERT_EQ(p, 4 * with.outlier_mask_bytes);
  const std::size_t header_bytes = std::size_t(stream - file->data()), masks_at = header_bytes + 4 + p;
  const std::size_t masks_end = masks_at + with.outlier_mask_bytes;
  auto decodePrefix = [&](std::size_t bytes, DecompressReport& report) {
    return decode(std::vector<uint8_t>(file->begin(), file->begin() + std::ptrdiff_t(bytes)), false, -1, &report);
  };
  // A prefix that holds the mask drops the file's outliers; one that ends before the mask does
  // not, and one cut inside it decodes the P bytes before it, as the prefix that ends there.
  DecompressReport holds, before, inside;
  Result<DecodedSurface> holding = decodePrefix(masks_end + 50, holds);
  Result<DecodedSurface> ending = decodePrefix(masks_at, before);
  Result<DecodedSurface> cut = decodePrefix(masks_end - 1, inside);
  ASSERT_TRUE(holding.ok() && ending.ok() && cut.ok()) << cut.status().toString();
  EXPECT_TRUE(holds.truncated && before.truncated && inside.truncated);
  EXPECT_FALSE(holds.masks_cut);
  EXPECT_EQ(holds.outlier_vertices, with.outlier_vertices);
  EXPECT_TRUE(before.masks_cut && inside.masks_cut);
  EXPECT_EQ(before.outlier_vertices + inside.outlier_vertices, 0u);
  ASSERT_EQ(ending->surfels.size() + before.gap_vertices, Icosphere::vertexCount(with.level));
  ASSERT_EQ(cut->surfels.size(), ending->surfels.size());
  for (std::size_t i = 0; i < cut->surfels.size(); ++i) ASSERT_EQ(cut->surfels.position[i], ending->surfels.position[i]) << i;
  DecompressReport shorter;
  ASSERT_TRUE(decodePrefix(header_bytes + 4 + p / 2, shorter).ok());
  EXPECT_TRUE(shorter.masks_cut);
  // Version 1.4's layout (the mask first, coded with the edge-end model, then all the
  // coefficients) decodes to the same surface.
  {
    const uint8_t* block = stream + 4 + p;
    std::size_t size = 0, used = 0;
    for (int shift = 0;; shift += 7) {
      size |= std::size_t(block[used] & 0x7F) << shift;
      if (!(block[used++] & 0x80)) break;
    }
    const int mask_level = block[used] & 0x7F;  // bit 7: the neighbour model
    const MaskModel model = block[used++] & 0x80 ? MaskModel::kNeighbours : MaskModel::kEdgeEnds;
    ASSERT_EQ(used + size, with.outlier_mask_bytes);
    Result<std::vector<uint8_t>> flags = decodeTrimMask(block + used, size, *Icosphere::get(mask_level), mask_level, model);
    ASSERT_TRUE(flags.ok()) << flags.status().toString();
    const std::vector<uint8_t> edge_ends =
        encodeTrimMask(*flags, *Icosphere::get(mask_level), mask_level, MaskModel::kEdgeEnds);
    std::vector<uint8_t> front;
    for (std::size_t left = edge_ends.size(); ; left >>= 7) {
      front.push_back(uint8_t((left & 0x7F) | (left >= 0x80 ? 0x80 : 0)));
      if (left < 0x80) break;
    }
    front.push_back(uint8_t(mask_level));
    front.insert(front.end(), edge_ends.begin(), edge_ends.end());
    front.insert(front.end(), stream + 4, stream + 4 + p);
    front.insert(front.end(), stream + 4 + p + with.outlier_mask_bytes, stream + view->stream_available);
    ContainerHeader legacy_header = view->header;
    legacy_header.flags &= uint8_t(~kFlagDeferredMasks);
    legacy_header.major = 1;
    legacy_header.minor = 4;
    const std::vector<uint8_t> legacy = writeContainer(legacy_header, front.data(), front.size());
    ASSERT_EQ(legacy[5], 4);
    Result<DecodedSurface> now = decode(*file), then = decode(legacy);
    ASSERT_TRUE(now.ok() && then.ok()) << then.status().toString();
    ASSERT_EQ(then->surfels.size(), now->surfels.size());
    for (std::size_t i = 0; i < now->surfels.size(); ++i) ASSERT_EQ(then->surfels.position[i], now->surfels.position[i]) << i;
  }
  // Below the mask's level, the flags of the vertices that level has apply; above, the new
  // vertices are kept.
  DecompressReport coarse, fine;
  ASSERT_TRUE(decode(*file, false, with.level - 1, &coarse).ok());
  ASSERT_TRUE(decode(*file, false, with.level + 1, &fine).ok());
  EXPECT_LE(coarse.outlier_vertices, with.outlier_vertices);
  EXPECT_EQ(fine.outlier_vertices, with.outlier_vertices);

  // A whole file whose masks do not fit behind P is refused (a prefix would decode without them).
  std::vector<uint8_t> far_p(stream, stream + view->stream_available);
  far_p[2] = 0x7F;
  const std::vector<uint8_t> misplaced = writeContainer(view->header, far_p.data(), far_p.size());
  Result<DecodedSurface> refused_p = decode(misplaced);
  ASSERT_FALSE(refused_p.ok());
  EXPECT_EQ(refused_p.status().code(), ErrorCode::kCorruptStream);
  EXPECT_NE(refused_p.status().message().find("do not fit"), std::string::npos) << refused_p.status().message();
  // The mask's level is the decoded surface's.
  std::vector<uint8_t> rewritten(stream, stream + view->stream_available);
  std::size_t at = 4 + p;
  while (rewritten[at] & 0x80) ++at;
  ASSERT_EQ(rewritten[at + 1] & 0x7F, with.level);  // bit 7: the model of the flags
  rewritten[at + 1] = uint8_t((rewritten[at + 1] & 0x80) | (with.level + 1));
  const std::vector<uint8_t> wrong_level = writeContainer(view->header, rewritten.data(), rewritten.size());
  Result<DecodedSurface> refused = decode(wrong_level);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), ErrorCode::kCorruptStream);
  const std::string expected = "outlier mask level " + std::to_string(with.level + 1) + " is not the surface's level " +
                               std::to_string(with.level);
  EXPECT_NE(refused.status().message().find(expected), std::string::npos) << refused.status().message();
}

TEST(OutlierMask, InASplitFileTheMaskIsOnTheColourGrid) {
  CompressOptions options = mismappedOptions();
  options.color = true;
  options.color_share = 0.3;
  options.level_offset = -1;
  options.color_level_offset = 1;
  CompressReport with, without;
  const auto [masked, unmasked] = withAndWithoutMask(options, with, without);
  ASSERT_TRUE(masked.ok() && unmasked.ok()) << masked.status().toString();
  ASSERT_EQ(with.level, 4);
  ASSERT_EQ(with.color_level, 5);
  ASSERT_GT(with.outlier_vertices, 0u);
  EXPECT_EQ(masked->size(), 3000u);
  Result<DecodedSurface> dropped = decode(*masked), plain = decode(*unmasked);
  ASSERT_TRUE(dropped.ok() && plain.ok());
  EXPECT_EQ(dropped->surfels.size(), Icosphere::vertexCount(5) - with.outlier_vertices);
  EXPECT_EQ(dropped->surfels.color.size(), dropped->surfels.size());
  // The encoder keeps the mask where D (D2 and the weighted Y MSE) falls.
  Result<PointMetrics> a = pointMetrics(blob(), dropped->surfels), b = pointMetrics(blob(), plain->surfels);
  ASSERT_TRUE(a.ok() && b.ok());
  auto distortion = [&](const PointMetrics& m) {
    return std::max(m.ref_to_test.d2_mse, m.test_to_ref.d2_mse) / (m.peak * m.peak) +
           options.color_importance * std::max(m.ref_to_test.y_mse, m.test_to_ref.y_mse);
  };
  EXPECT_LT(distortion(*a), distortion(*b));
}

TEST(OutlierMask, SameBytesWithOneAndTwoThreads) {
  const int threads = omp_get_max_threads();
  CompressReport report;
  omp_set_num_threads(1);
  Result<std::vector<uint8_t>> one = compress(blob(), mismappedOptions(), &report);
  omp_set_num_threads(2);
  Result<std::vector<uint8_t>> two = compress(blob(), mismappedOptions());
  omp_set_num_threads(threads);
  ASSERT_TRUE(one.ok() && two.ok());
  EXPECT_GT(report.outlier_vertices, 0u);
  EXPECT_EQ(*one, *two);
}

TEST(OutlierMask, AWellMappedSurfaceSendsNone) {
  // The blob's own map (radial, no crushed part): nothing decodes far off the input.
  CompressOptions options;
  options.bytes = 3000;
  options.color = false;
  options.level_offset = 0;
  options.sphere.resize(blob().size());
  for (std::size_t i = 0; i < blob().size(); ++i) options.sphere[i] = blob().position[i].normalized();
  CompressReport report;
  Result<std::vector<uint8_t>> file = compress(blob(), options, &report);
  ASSERT_TRUE(file.ok()) << file.status().toString();
  EXPECT_EQ(report.outlier_vertices, 0u);
  EXPECT_EQ(headerFlags(*file) & kFlagOutlierMask, 0);
}

}  // namespace
}  // namespace surfelwave
