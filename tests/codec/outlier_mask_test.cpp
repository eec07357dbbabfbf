// The outlier mask (FORMAT.md §3.4): decoded vertices far off the input, flagged by the encoder
// from its own decoded file and dropped by the decoder.
#include <gtest/gtest.h>
#include <omp.h>

#include "blob_fixture.h"
#include "coding/container.h"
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
  EXPECT_EQ((*masked)[5], 4);  // version 1.4
  EXPECT_EQ((*masked)[15] & kFlagOutlierMask, kFlagOutlierMask);
  EXPECT_EQ((*unmasked)[15] & kFlagOutlierMask, 0);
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
  // A prefix keeps the mask (it precedes the coefficients) and drops the same vertices.
  for (std::size_t bytes : {std::size_t(1000), std::size_t(2000)}) {
    DecompressReport report;
    Result<DecodedSurface> prefix = decode(std::vector<uint8_t>(file->begin(), file->begin() + std::ptrdiff_t(bytes)),
                                           false, -1, &report);
    ASSERT_TRUE(prefix.ok()) << bytes << ": " << prefix.status().toString();
    EXPECT_TRUE(report.truncated);
    EXPECT_EQ(report.outlier_vertices, with.outlier_vertices) << bytes;
  }
  // Below the mask's level, the flags of the vertices that level has apply; above, the new
  // vertices are kept.
  DecompressReport coarse, fine;
  ASSERT_TRUE(decode(*file, false, with.level - 1, &coarse).ok());
  ASSERT_TRUE(decode(*file, false, with.level + 1, &fine).ok());
  EXPECT_LE(coarse.outlier_vertices, with.outlier_vertices);
  EXPECT_EQ(fine.outlier_vertices, with.outlier_vertices);

  // The mask's level is the decoded surface's (the blob is closed: the outlier mask opens the stream).
  Result<ContainerView> view = readContainer(file->data(), file->size());
  ASSERT_TRUE(view.ok());
  ASSERT_EQ(view->header.flags & (kFlagTrimMask | kFlagSnapMask), 0);
  std::vector<uint8_t> stream(view->stream, view->stream + view->stream_available);
  std::size_t at = 0;
  while (stream[at] & 0x80) ++at;
  ASSERT_EQ(stream[at + 1], with.level);
  stream[at + 1] = uint8_t(with.level + 1);
  const std::vector<uint8_t> wrong_level = writeContainer(view->header, stream.data(), stream.size());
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
  EXPECT_EQ((*file)[15] & kFlagOutlierMask, 0);
}

}  // namespace
}  // namespace surfelwave
