// Colour in its own stream (issue 7): the split, the automatic share, and what colour costs.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "blob_fixture.h"
#include "coding/container.h"
#include "coding/stream_interleave.h"
#include "sphere/icosphere.h"
#include "surfelwave/codec.h"
#include "surfelwave/metrics.h"

namespace surfelwave {
namespace {

std::vector<uint8_t> compressOrFail(const SurfelSet& surfels, CompressOptions options, CompressReport* report = nullptr) {
  Result<std::vector<uint8_t>> file = compress(surfels, options, report);
  EXPECT_TRUE(file.ok()) << file.status().toString();
  return file.ok() ? *file : std::vector<uint8_t>{};
}

SurfelSet decodeOrFail(const std::vector<uint8_t>& file) {
  Result<DecodedSurface> out = decompress(file.data(), file.size());
  EXPECT_TRUE(out.ok()) << out.status().toString();
  return out.ok() ? out->surfels : SurfelSet{};
}

// The geometry and colour streams a split file holds.
std::pair<std::vector<uint8_t>, std::vector<uint8_t>> streamsOf(const std::vector<uint8_t>& file) {
  Result<ContainerView> view = readContainer(file.data(), file.size());
  EXPECT_TRUE(view.ok());
  if (!view.ok()) return {};
  const ContainerHeader& h = view->header;
  EXPECT_TRUE(h.flags & kFlagSplitColor);
  EXPECT_FALSE(h.flags & kFlagTrimMask);  // the blob is closed: the streams start right after the header
  std::vector<uint8_t> geometry, color;
  deinterleaveStreams(view->stream, view->stream_available, h.color_share, h.geometry_stream_bytes,
                      h.color_stream_bytes, geometry, color);
  return {geometry, color};
}

// D of the automatic split: D2 MSE / p² + importance · Y MSE, both symmetric.
double combinedDistortion(const SurfelSet& reference, const SurfelSet& decoded, double importance) {
  Result<PointMetrics> m = pointMetrics(reference, decoded);
  EXPECT_TRUE(m.ok());
  return std::max(m->ref_to_test.d2_mse, m->test_to_ref.d2_mse) / (m->peak * m->peak) +
         importance * std::max(m->ref_to_test.y_mse, m->test_to_ref.y_mse);
}

bool hasStage(const CompressReport& report, const std::string& name) {
  for (const StageTime& stage : report.stages)
    if (stage.stage == name) return true;
  return false;
}

TEST(ColorCodec, ByDefaultColourHasItsOwnStreamAndTheBudgetIsExact) {
  CompressOptions options;
  options.bytes = 1600;
  CompressReport report;
  const std::vector<uint8_t> file = compressOrFail(blob(), options, &report);
  EXPECT_EQ(file.size(), 1600u);
  EXPECT_TRUE(report.split_color);
  EXPECT_EQ(report.header_bytes, 75u);  // version 2.0 with split colour, 3000 surfels
  EXPECT_EQ(report.geometry_stream_bytes + report.color_stream_bytes, 1600u - 75u);
  EXPECT_GE(report.split_trials, 3);
  const auto [geometry, color] = streamsOf(file);
  EXPECT_EQ(geometry.size(), report.geometry_stream_bytes);
  EXPECT_EQ(color.size(), report.color_stream_bytes);
  const SurfelSet out = decodeOrFail(file);
  ASSERT_TRUE(out.hasColors());
  // The grid level is chosen on the geometry: J = 5 with and without the area warp, then J − 1
  // and J − 2, and the other map on the coarser level when one wins (the geometry is then tried
  // on the colour grid too, which may take the file back to J).
  const bool took_coarser = report.level < 5 || hasStage(report, "geometry on the colour grid");
  EXPECT_EQ(report.level_trials, took_coarser ? 5 : 4);
  // Colour is never sampled on a grid coarser than J = 5 (the first with more vertices than the
  // blob's 3000 surfels), and the decoder puts out one surfel per colour grid vertex.
  EXPECT_EQ(report.color_level, std::max(report.level, 5));
  EXPECT_EQ(out.size(), Icosphere::vertexCount(report.color_level));
}

TEST(ColorCodec, TheAutomaticSplitIsNoWorseThanTheFixedShares) {
  for (std::size_t bytes : {800, 2400}) {
    CompressOptions options;
    options.bytes = bytes;
    CompressReport report;
    const SurfelSet automatic = decodeOrFail(compressOrFail(blob(), options, &report));
    const double chosen = combinedDistortion(blob(), automatic, options.color_importance);
    EXPECT_DOUBLE_EQ(chosen, report.split_distortion);
    for (double share : {0.1, 0.25, 0.5}) {
      options.color_share = share;
      CompressReport fixed_report;
      const SurfelSet fixed = decodeOrFail(compressOrFail(blob(), options, &fixed_report));
      EXPECT_NEAR(fixed_report.color_share, share, 1e-4);
      EXPECT_LE(chosen, combinedDistortion(blob(), fixed, options.color_importance)) << bytes << " " << share;
    }
  }
}

TEST(ColorCodec, ColourErrorFallsWithRate) {
  double previous = 0.0;
  for (std::size_t bytes : {600, 1200, 2400, 4800}) {
    CompressOptions options;
    options.bytes = bytes;
    options.color_share = 0.5;
    Result<PointMetrics> m = pointMetrics(blob(), decodeOrFail(compressOrFail(blob(), options)));
    ASSERT_TRUE(m.ok());
    EXPECT_GT(m->y_psnr, previous) << bytes;
    previous = m->y_psnr;
  }
  EXPECT_GT(previous, 35.0);
}

TEST(ColorCodec, AConstantColourSpendsAlmostNoColourBits) {
  SurfelSet flat = blob();
  for (Eigen::Vector3f& c : flat.color) c = Eigen::Vector3f(0.8f, 0.4f, 0.2f);
  CompressOptions options;
  options.bytes = 1600;
  CompressReport report;
  const std::vector<uint8_t> file = compressOrFail(flat, options, &report);
  EXPECT_LE(report.color_stream_bytes, 12u);  // the 7-byte stream header and a few bytes
  EXPECT_GE(report.geometry_stream_bytes, 1600u - 75u - 12u);
  const SurfelSet out = decodeOrFail(file);
  ASSERT_TRUE(out.hasColors());
  for (const Eigen::Vector3f& c : out.color) ASSERT_LT((c - Eigen::Vector3f(0.8f, 0.4f, 0.2f)).cwiseAbs().maxCoeff(), 1e-4f);
}

TEST(ColorCodec, AColourOnlyChangeChangesOnlyTheColourStream) {
  SurfelSet recoloured = blob();
  for (Eigen::Vector3f& c : recoloured.color) c = Eigen::Vector3f(c.z(), 1.0f - c.y(), c.x());
  CompressOptions options;
  options.bytes = 1600;
  options.color_share = 0.3;  // the automatic share may differ with the colour, and so the geometry's bytes
  const std::vector<uint8_t> a = compressOrFail(blob(), options), b = compressOrFail(recoloured, options);
  ASSERT_EQ(a.size(), b.size());
  const auto [geometry_a, color_a] = streamsOf(a);
  const auto [geometry_b, color_b] = streamsOf(b);
  EXPECT_EQ(geometry_a, geometry_b);
  EXPECT_NE(color_a, color_b);
  const SurfelSet out_a = decodeOrFail(a), out_b = decodeOrFail(b);
  ASSERT_EQ(out_a.size(), out_b.size());
  EXPECT_EQ(out_a.position, out_b.position);
  EXPECT_NE(out_a.color, out_b.color);
}

TEST(ColorCodec, GreyInputDecodesGrey) {
  SurfelSet grey = blob();
  for (std::size_t i = 0; i < grey.size(); ++i) {
    const float g = float(0.5 + 0.4 * std::sin(7.0 * grey.position[i].x()) * std::cos(5.0 * grey.position[i].y()));
    grey.color[i] = Eigen::Vector3f(g, g, g);
  }
  CompressOptions options;
  options.bytes = 2400;
  const SurfelSet out = decodeOrFail(compressOrFail(grey, options));
  ASSERT_TRUE(out.hasColors());
  for (const Eigen::Vector3f& c : out.color) {
    ASSERT_LT(std::abs(c.x() - c.y()), 1.0f / 255.0f);
    ASSERT_LT(std::abs(c.y() - c.z()), 1.0f / 255.0f);
  }
  Result<PointMetrics> m = pointMetrics(grey, out);
  ASSERT_TRUE(m.ok());
  EXPECT_GT(m->y_psnr, 30.0);
}

TEST(ColorCodec, AFinerColourGridSubdividesTheSameGeometry) {
  CompressOptions options;
  options.bytes = 1600;
  options.color_share = 0.4;
  options.level_offset = 0;
  // The cell fit moves the geometry's vertices only where the decoder outputs its grid, so it would
  // code the two geometries differently.
  options.fit_cells = false;
  CompressReport coarse_report, fine_report;
  const SurfelSet coarse = decodeOrFail(compressOrFail(blob(), options, &coarse_report));
  options.color_level_offset = 1;
  const std::vector<uint8_t> fine_file = compressOrFail(blob(), options, &fine_report);
  const SurfelSet fine = decodeOrFail(fine_file);
  EXPECT_EQ(coarse_report.color_level, 5);
  EXPECT_EQ(fine_report.color_level, 6);
  EXPECT_EQ(streamsOf(fine_file).first.size(), coarse_report.geometry_stream_bytes);
  ASSERT_EQ(coarse.size(), 10242u);
  ASSERT_EQ(fine.size(), 40962u);
  // The geometry stream is the same: the level-5 vertices stay where they were.
  for (std::size_t v = 0; v < coarse.size(); ++v) ASSERT_LT((coarse.position[v] - fine.position[v]).norm(), 1e-12) << v;
  Result<PointMetrics> coarse_metrics = pointMetrics(blob(), coarse), fine_metrics = pointMetrics(blob(), fine);
  ASSERT_TRUE(coarse_metrics.ok() && fine_metrics.ok());
  EXPECT_GT(fine_metrics->y_psnr, 30.0);
  EXPECT_GT(coarse_metrics->y_psnr, 30.0);
}

// The largest distance of a decoded point from the nearest input surfel's tangent plane.
double farthestFromTangentPlanes(const SurfelSet& input, const SurfelSet& decoded) {
  double farthest = 0.0;
  for (const Eigen::Vector3d& p : decoded.position) {
    std::size_t nearest = 0;
    for (std::size_t i = 1; i < input.size(); ++i)
      if ((input.position[i] - p).squaredNorm() < (input.position[nearest] - p).squaredNorm()) nearest = i;
    farthest = std::max(farthest, std::abs(input.normal[nearest].dot(p - input.position[nearest])));
  }
  return farthest;
}

TEST(ColorCodec, AFinerColourGridSnapsTheVerticesTheButterflyPutsOffTheSurface) {
  CompressOptions options;
  options.bytes = 6000;
  options.color_share = 0.4;
  options.level_offset = 0;
  options.area_warp = 0.0;
  options.sphere = crushedCapMap(blob());
  CompressReport coarse_report, fine_report;
  const SurfelSet coarse = decodeOrFail(compressOrFail(blob(), options, &coarse_report));
  options.color_level_offset = 1;
  const std::vector<uint8_t> fine_file = compressOrFail(blob(), options, &fine_report);
  const SurfelSet fine = decodeOrFail(fine_file);
  EXPECT_EQ(coarse_report.snapped_vertices, 0u);
  EXPECT_GT(fine_report.snapped_vertices, 0u);
  EXPECT_EQ(fine_file[4], 2);  // version 2.0
  ASSERT_EQ(fine.size(), 40962u);
  const double coarse_far = farthestFromTangentPlanes(blob(), coarse), fine_far = farthestFromTangentPlanes(blob(), fine);
  // Unsnapped, the butterfly put a point 0.20 off the surface here (0.034 on the coarse grid).
  EXPECT_LT(fine_far, 1.5 * coarse_far);
  // The mask's level is the colour level (the blob is closed: the masks' offset P opens the
  // stream, and the snap mask follows P coefficient bytes).
  Result<ContainerView> view = readContainer(fine_file.data(), fine_file.size());
  ASSERT_TRUE(view.ok());
  ASSERT_TRUE(view->header.flags & kFlagDeferredMasks);
  std::vector<uint8_t> stream(view->stream, view->stream + view->stream_available);
  std::size_t at = 4 + (std::size_t(stream[0]) | std::size_t(stream[1]) << 8 | std::size_t(stream[2]) << 16);
  while (stream[at] & 0x80) ++at;
  ASSERT_EQ(stream[at + 1] & 0x7F, 6);  // bit 7: the model of the flags
  stream[at + 1] = uint8_t((stream[at + 1] & 0x80) | 7);
  const std::vector<uint8_t> wrong_level = writeContainer(view->header, stream.data(), stream.size());
  Result<DecodedSurface> refused = decompress(wrong_level.data(), wrong_level.size());
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), ErrorCode::kCorruptStream);
  EXPECT_NE(refused.status().message().find("snap mask level 7 is not the colour level 6"), std::string::npos)
      << refused.status().message();
}

TEST(ColorCodec, TheAutomaticColourLevelKeepsTheBetterOfTheTwo) {
  CompressOptions options;
  options.bytes = 6000;  // 16 bits per surfel: the colour stream holds more than a bit per level-5 vertex
  options.level_offset = 0;
  CompressReport automatic_report;
  const std::vector<uint8_t> automatic = compressOrFail(blob(), options, &automatic_report);
  double distortion[2];
  int trials[2];
  for (int offset : {0, 1}) {
    options.color_level_offset = offset;
    CompressReport report;
    distortion[offset] = combinedDistortion(blob(), decodeOrFail(compressOrFail(blob(), options, &report)),
                                            options.color_importance);
    trials[offset] = report.split_trials;
    EXPECT_EQ(report.color_level, 5 + offset);
  }
  EXPECT_EQ(automatic_report.split_trials, trials[0] + trials[1]);  // both levels were tried
  EXPECT_DOUBLE_EQ(automatic_report.split_distortion, std::min(distortion[0], distortion[1]));
  EXPECT_EQ(automatic_report.color_level, distortion[1] < distortion[0] ? 6 : 5);
  EXPECT_DOUBLE_EQ(combinedDistortion(blob(), decodeOrFail(automatic), options.color_importance),
                   automatic_report.split_distortion);
}

SurfelSet decodeAtLevel(const std::vector<uint8_t>& file, int level) {
  DecompressOptions options;
  options.level = level;
  Result<DecodedSurface> out = decompress(file.data(), file.size(), options);
  EXPECT_TRUE(out.ok()) << out.status().toString();
  return out.ok() ? out->surfels : SurfelSet{};
}

// D2 MSE in units of the peak squared, symmetric (the worse direction).
double d2Mse(const SurfelSet& reference, const SurfelSet& decoded) {
  Result<PointMetrics> m = pointMetrics(reference, decoded);
  EXPECT_TRUE(m.ok());
  return std::max(m->ref_to_test.d2_mse, m->test_to_ref.d2_mse) / (m->peak * m->peak);
}

TEST(ColorCodec, TheAutomaticSnapReachKeepsTheBetterOfTheTwo) {
  CompressOptions options;
  options.bytes = 6000;
  options.level_offset = 0;
  options.color_level_offset = 1;  // one refined level: the coarser reach snaps a subset
  options.area_warp = 0.0;
  options.sphere = crushedCapMap(blob());
  CompressReport automatic_report;
  const std::vector<uint8_t> automatic = compressOrFail(blob(), options, &automatic_report);
  EXPECT_TRUE(hasStage(automatic_report, "coarser snap"));
  double distortion[2];
  std::size_t snapped[2];
  int trials[2];
  const double reach[2] = {0.5, 2.0};
  for (int k : {0, 1}) {
    options.snap_plane_factor = reach[k];
    CompressReport report;
    distortion[k] = combinedDistortion(blob(), decodeOrFail(compressOrFail(blob(), options, &report)),
                                       options.color_importance);
    EXPECT_FALSE(hasStage(report, "coarser snap"));
    snapped[k] = report.snapped_vertices;
    trials[k] = report.split_trials;
  }
  EXPECT_GT(snapped[0], snapped[1]);
  EXPECT_EQ(automatic_report.split_trials, trials[0] + trials[1]);
  EXPECT_DOUBLE_EQ(automatic_report.split_distortion, std::min(distortion[0], distortion[1]));
  EXPECT_EQ(automatic_report.snapped_vertices, distortion[1] < distortion[0] ? snapped[1] : snapped[0]);
  EXPECT_DOUBLE_EQ(combinedDistortion(blob(), decodeOrFail(automatic), options.color_importance),
                   automatic_report.split_distortion);
}

TEST(ColorCodec, ASnapReachThatIsNotPositiveAndFiniteIsRefused) {
  CompressOptions options;
  options.bytes = 900;
  for (double bad : {0.0, -1.0, std::numeric_limits<double>::infinity(), std::nan("")}) {
    options.snap_plane_factor = bad;
    Result<std::vector<uint8_t>> refused = compress(blob(), options);
    ASSERT_FALSE(refused.ok()) << bad;
    EXPECT_EQ(refused.status().code(), ErrorCode::kInvalidArgument) << bad;
    EXPECT_NE(refused.status().message().find("snap reach"), std::string::npos) << refused.status().message();
  }
}

// D of the automatic split with the geometry on `level_offset` from J (the file's report).
double distortionAtLevelOffset(CompressOptions options, int level_offset) {
  options.level_offset = level_offset;
  CompressReport report;
  compressOrFail(blob(), options, &report);
  return report.split_distortion;
}

TEST(ColorCodec, WhereTheGeometryWouldBeRefinedTheColourGridsOwnLevelIsTriedToo) {
  // At these budgets the level search takes level 4 for the blob's geometry; colour is on level 5
  // (J) at least, and the geometry on level 5 does better (at 800 or 2400 bytes it does not).
  for (std::size_t bytes : {1000, 2800}) {
    CompressOptions options;
    options.bytes = bytes;
    CompressReport report;
    const std::vector<uint8_t> file = compressOrFail(blob(), options, &report);
    // Coded on the colour grid's level by one of the two trials that can (the share far from the
    // search's 0.25 codes both neighbouring levels first).
    EXPECT_TRUE(hasStage(report, "geometry on the colour grid") || hasStage(report, "color split on the next level"))
        << bytes;
    EXPECT_EQ(report.level, 5) << bytes;
    EXPECT_EQ(report.color_level, 5) << bytes;
    EXPECT_FALSE(hasStage(report, "geometry check")) << bytes;  // nothing is refined
    EXPECT_EQ(report.geometry_d2_loss_db, 0.0) << bytes;
    // No worse than level 5 on the warped map (the search may have kept the map as it is).
    EXPECT_LE(report.split_distortion, distortionAtLevelOffset(options, 0)) << bytes;
    EXPECT_LT(report.split_distortion, distortionAtLevelOffset(options, -1)) << bytes;
    EXPECT_DOUBLE_EQ(combinedDistortion(blob(), decodeOrFail(file), options.color_importance), report.split_distortion);
  }
}

TEST(ColorCodec, ARefinedSplitFileReportsWhatTheRefinementDoesToD2) {
  // With the cap crushed, the coarser geometry (level 3, J − 2, at this budget) under level-5
  // colour (some vertices snapped) has a lower D than the geometry on level 5, and decodes to a
  // better D2 than its own grid alone.
  CompressOptions options;
  options.bytes = 400;
  options.area_warp = 0.0;
  options.drop_outliers = false;  // with the outlier mask, level 5 is kept here
  options.snap_plane_factor = 0.5;  // the reach examined here (the automatic one also tries 2)
  options.sphere = crushedCapMap(blob());
  CompressReport report;
  const std::vector<uint8_t> file = compressOrFail(blob(), options, &report);
  ASSERT_EQ(report.level, 3);
  ASSERT_EQ(report.color_level, 5);
  EXPECT_GT(report.snapped_vertices, 0u);
  EXPECT_TRUE(hasStage(report, "geometry on the colour grid"));
  EXPECT_DOUBLE_EQ(report.split_distortion, distortionAtLevelOffset(options, -2));
  EXPECT_LT(report.split_distortion, distortionAtLevelOffset(options, 0));
  const double decoded = d2Mse(blob(), decodeOrFail(file)), grid = d2Mse(blob(), decodeAtLevel(file, 3));
  EXPECT_LT(decoded, grid);
  EXPECT_NEAR(report.geometry_d2_loss_db, 10.0 * std::log10(decoded / grid), 1e-9);
}

TEST(ColorCodec, JointColourIsThePapersSingleStream) {
  CompressOptions options;
  options.bytes = 1600;
  options.joint_color = true;
  CompressReport report;
  const std::vector<uint8_t> file = compressOrFail(blob(), options, &report);
  EXPECT_EQ(file.size(), 1600u);
  EXPECT_FALSE(report.split_color);
  EXPECT_EQ(report.header_bytes, 144u);
  EXPECT_EQ(file[5], 1);  // version 1.1
  EXPECT_TRUE(decodeOrFail(file).hasColors());
}

}  // namespace
}  // namespace surfelwave
