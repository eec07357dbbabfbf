#include "surfelwave/codec.h"

#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "blob_fixture.h"
#include "coding/container.h"
#include "surfelwave/generate.h"
#include "sphere/icosphere.h"
#include "surfelwave/metrics.h"
#include "surfelwave/prep.h"
#include "util/knn.h"

namespace surfelwave {
namespace {

constexpr uint8_t kFlagTrimMaskForTests = 1;  // docs/FORMAT.md: the header's flags, bit 0

double diagonal(const SurfelSet& s) {
  Eigen::Vector3d lo = s.position[0], hi = s.position[0];
  for (const auto& p : s.position) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  return (hi - lo).norm();
}

// Calls visit(p, nearest) for every point p of a with the index of its nearest point in b.
template <class Visit>
void forEachNearest(const SurfelSet& a, const SurfelSet& b, Visit&& visit) {
  PointKdTree tree(b.position);
  for (const auto& p : a.position) {
    uint32_t index;
    double d2;
    tree.knn(p, 1, &index, &d2);
    visit(p, index);
  }
}

// RMS point-to-plane distance from every point of a to its nearest neighbour's tangent plane in b.
double directedRms(const SurfelSet& a, const SurfelSet& b) {
  double sum = 0.0;
  forEachNearest(a, b, [&](const Eigen::Vector3d& p, uint32_t index) {
    const double h = (p - b.position[index]).dot(b.normal[index]);
    sum += h * h;
  });
  return std::sqrt(sum / double(a.size()));
}

// Symmetric RMS point-to-plane error (D2) in units of the input's bounding-box diagonal.
double symmetricError(const SurfelSet& original, const SurfelSet& decoded) {
  return std::max(directedRms(original, decoded), directedRms(decoded, original)) / diagonal(original);
}

std::vector<uint8_t> compressed(std::size_t bytes, bool color = true, DetailFrames frames = DetailFrames::kAuto,
                                double color_share = -1.0, bool joint_color = false) {
  CompressOptions options;
  options.bytes = bytes;
  options.level_offset = 0;  // the tests below count the vertices of the level-5 grid
  options.color = color;
  options.frames = frames;
  options.color_share = color_share;
  options.joint_color = joint_color;
  Result<std::vector<uint8_t>> file = compress(blob(), options);
  EXPECT_TRUE(file.ok()) << file.status().toString();
  return file.ok() ? *file : std::vector<uint8_t>{};
}

DecodedSurface decoded(const std::vector<uint8_t>& file, std::size_t max_bytes = SIZE_MAX) {
  DecompressOptions options;
  options.max_bytes = max_bytes;
  Result<DecodedSurface> out = decompress(file.data(), file.size(), options);
  EXPECT_TRUE(out.ok()) << out.status().toString();
  return out.ok() ? *out : DecodedSurface{};
}

TEST(Codec, ByteBudgetIsMetExactlyAndTheErrorFallsWithRate) {
  double previous = 1.0;
  for (std::size_t bytes : {200, 400, 800, 1600, 3200}) {
    const std::vector<uint8_t> file = compressed(bytes);
    EXPECT_EQ(file.size(), bytes);
    const DecodedSurface out = decoded(file);
    ASSERT_EQ(out.surfels.size(), 10242u);  // level 5: the first with more vertices than 3000 surfels
    EXPECT_TRUE(out.surfels.hasNormals());
    EXPECT_TRUE(out.surfels.hasRadii());
    EXPECT_TRUE(out.surfels.hasColors());
    const double error = symmetricError(blob(), out.surfels);
    EXPECT_LT(error, previous) << bytes;
    previous = error;
  }
  // Measured: 0.0203, 0.0049, 0.0016, 0.00089, 0.00048 (point-to-plane RMS, d_bb units).
  EXPECT_LT(previous, 0.001);
}

// With the frames and the colour split fixed: the automatic choices may differ at another budget.
// Joint colour: the whole surface is the same. Split colour: the geometry is; the colour is
// sampled at the geometry each file was made for, so it differs.
TEST(Codec, APrefixDecodesToTheSameSurfaceAsThatBudget) {
  for (bool joint : {true, false})
    for (DetailFrames frames : {DetailFrames::kLocal, DetailFrames::kXyz}) {
      const std::vector<uint8_t> full = compressed(3200, true, frames, 0.3, joint);
      for (std::size_t bytes : {300, 1000}) {
        const DecodedSurface cut = decoded(full, bytes);
        const DecodedSurface budget = decoded(compressed(bytes, true, frames, 0.3, joint));
        ASSERT_EQ(cut.surfels.size(), budget.surfels.size());
        for (std::size_t i = 0; i < cut.surfels.size(); ++i) {
          ASSERT_EQ(cut.surfels.position[i], budget.surfels.position[i]) << joint << " " << bytes << " " << i;
          if (joint) {
            ASSERT_EQ(cut.surfels.color[i], budget.surfels.color[i]) << bytes << " " << i;
          }
        }
      }
    }
}

TEST(Codec, ProgressIsAnnouncedInOrderFromTheFirstStageToDone) {
  std::vector<std::pair<std::string, double>> announced;
  CompressOptions options;
  options.bytes = 600;
  options.progress = [&](const std::string& stage, double fraction) { announced.emplace_back(stage, fraction); };
  ASSERT_TRUE(compress(blob(), options).ok());
  ASSERT_GE(announced.size(), 8u);
  EXPECT_EQ(announced.front(), (std::pair<std::string, double>{"attributes", 0.0}));
  EXPECT_EQ(announced.back(), (std::pair<std::string, double>{"done", 1.0}));
  std::vector<std::string> stages;
  for (std::size_t k = 0; k < announced.size(); ++k) {
    stages.push_back(announced[k].first);
    if (k > 0) {
      EXPECT_GE(announced[k].second, announced[k - 1].second) << announced[k].first;
    }
  }
  for (const char* stage : {"map", "map: graph", "map: references", "map: spherical MDS", "map: fold-free map",
                            "map: measures", "area warp", "level search"})
    EXPECT_NE(std::find(stages.begin(), stages.end(), stage), stages.end()) << stage;
}

TEST(Codec, EveryPrefixDecodesOrFailsCleanly) {
  const std::vector<uint8_t> full = compressed(600);
  const std::size_t header = readContainer(full.data(), full.size())->header_size;
  EXPECT_EQ(header, 75u);  // version 2.0 with split colour, 3000 surfels
  for (std::size_t cut = 0; cut <= full.size(); ++cut) {
    std::vector<uint8_t> prefix(full.begin(), full.begin() + std::ptrdiff_t(cut));  // exact size for ASan
    DecompressReport report;
    Result<DecodedSurface> out = decompress(prefix.data(), prefix.size(), {}, &report);
    if (cut < header + 7) {  // the container header (split colour) and the geometry zerotree's own
      ASSERT_FALSE(out.ok()) << cut;
      EXPECT_TRUE(out.status().code() == ErrorCode::kTruncated || out.status().code() == ErrorCode::kEmptyFile);
    } else {
      ASSERT_TRUE(out.ok()) << cut << " " << out.status().toString();
      EXPECT_EQ(report.truncated, cut < full.size());
      EXPECT_EQ(out->surfels.size(), 10242u);
    }
  }
}

TEST(Codec, SameBytesWithOneAndTwoThreads) {
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  const std::vector<uint8_t> one = compressed(700);
  omp_set_num_threads(2);
  const std::vector<uint8_t> two = compressed(700);
  omp_set_num_threads(threads);
  EXPECT_EQ(one, two);
}

// eq. 3 costs compress one Dijkstra run per sample surfel and the grid's flipped fraction a query
// per grid triangle, and the file depends on neither: they are measured only on request, and eq. 3
// then equals the map stage's own.
TEST(Codec, TheMapsQualityIsMeasuredOnlyOnRequestAndChangesNoByte) {
  CompressOptions options;
  options.bytes = 500;
  options.level_offset = 0;
  CompressReport plain, measured;
  Result<std::vector<uint8_t>> plain_file = compress(blob(), options, &plain);
  options.measure_map_quality = true;
  Result<std::vector<uint8_t>> measured_file = compress(blob(), options, &measured);
  ASSERT_TRUE(plain_file.ok() && measured_file.ok());
  EXPECT_EQ(*plain_file, *measured_file);
  EXPECT_TRUE(std::isnan(plain.mapping.mapping_error_rms));
  EXPECT_TRUE(std::isnan(plain.flipped_grid_fraction));
  EXPECT_EQ(measured.flipped_grid_fraction, 0.0);  // the blob's map is fold-free
  MappingOptions mapping;
  mapping.topology = false;
  MappingReport alone;
  ASSERT_TRUE(mapToSphere(blob(), mapping, &alone).ok());
  EXPECT_GT(alone.mapping_error_rms, 0.0);
  EXPECT_EQ(measured.mapping.mapping_error_rms, alone.mapping_error_rms);
}

// The area warp (off by default) on a closed surface: it runs its steps, evens the density out,
// changes the stream, decodes to the whole grid, and gives the same bytes with one thread and with
// two. It is not free: this blob's map crushes nothing, and the warp raised the RMS distance from
// the input to the decoded surface from 7.6e-4 to 1.2e-3 (the bound below is 2×).
TEST(Codec, AreaWarpEvensTheMapAndKeepsTheStreamDeterministic) {
  CompressOptions options;
  options.bytes = 1500;
  options.level_offset = 0;
  options.color = false;
  options.area_warp = 0.1;
  const SurfelSet input = blob();
  const int threads = omp_get_max_threads();
  CompressReport report;
  omp_set_num_threads(1);
  Result<std::vector<uint8_t>> one = compress(input, options, &report);
  omp_set_num_threads(2);
  Result<std::vector<uint8_t>> two = compress(input, options);
  omp_set_num_threads(threads);
  ASSERT_TRUE(one.ok() && two.ok());
  EXPECT_EQ(*one, *two);
  EXPECT_GT(report.area_warp_steps, 0);
  EXPECT_LT(report.area_spread_after, report.area_spread_before);
  options.area_warp = 0.0;
  CompressReport plain_report;
  Result<std::vector<uint8_t>> plain = compress(input, options, &plain_report);
  ASSERT_TRUE(plain.ok());
  EXPECT_EQ(plain_report.area_warp_steps, 0);
  EXPECT_NE(*plain, *one);
  const DecodedSurface warped = decoded(*one);
  EXPECT_EQ(warped.surfels.size(), 10242u);
  EXPECT_LT(directedRms(input, warped.surfels), 2.0 * directedRms(input, decoded(*plain).surfels));
}

TEST(Codec, GeometryOnlyAndRefinedOutput) {
  const std::vector<uint8_t> file = compressed(500, /*color=*/false);
  DecompressOptions options;
  options.level = 6;
  Result<DecodedSurface> fine = decompress(file.data(), file.size(), options);
  ASSERT_TRUE(fine.ok());
  EXPECT_EQ(fine->surfels.size(), 40962u);
  EXPECT_FALSE(fine->surfels.hasColors());
  EXPECT_EQ(fine->mesh.triangles.size(), 81920u);
  options.level = 3;
  Result<DecodedSurface> coarse = decompress(file.data(), file.size(), options);
  ASSERT_TRUE(coarse.ok());
  EXPECT_EQ(coarse->surfels.size(), 642u);
  // Refinement interpolates: the coded level's vertices keep their positions.
  const DecodedSurface coded = decoded(file);
  for (std::size_t i = 0; i < coded.surfels.size(); ++i)
    EXPECT_LT((fine->surfels.position[i] - coded.surfels.position[i]).norm(), 1e-9 * diagonal(blob()));
  // A coarser level is the coded surface at that level's vertices, not the wavelet's coarse signal.
  EXPECT_GT(coded.surfels.size(), coarse->surfels.size());
  for (std::size_t i = 0; i < coarse->surfels.size(); ++i)
    EXPECT_TRUE(coarse->surfels.position[i] == coded.surfels.position[i]) << i;
  // The blob's map crushes nothing: no grid edge spans a gap.
  DecompressReport report;
  options.level = 6;
  ASSERT_TRUE(decompress(file.data(), file.size(), options, &report).ok());
  EXPECT_EQ(report.gap_vertices, 0u);
}

// A shared model (`relative` under the shared data folder) as surfels; nullopt without the shared data.
std::optional<SurfelSet> sharedModel(const std::string& relative) {
  const std::string path = std::string(SURFELWAVE_SHARED_DATA) + "/" + relative;
  if (!std::filesystem::exists(path)) return std::nullopt;
  Result<SurfelSet> model = loadSurfels(path);
  if (!model.ok()) {
    ADD_FAILURE() << model.status().toString();
    return std::nullopt;
  }
  return std::move(*model);
}

// The shared bunny.off (3485 surfels), whose map crushes the ears.
std::optional<SurfelSet> sharedBunny() { return sharedModel("bunny/bunny.off"); }

// A file decoded without and with its gap vertices (DecompressOptions::keep_gaps): the reports,
// the kept output's size, and what dropping them gains in D2 (symmetric, and decoded → input).
struct GapDrop {
  DecompressReport dropped, kept;
  std::size_t kept_surfels = 0;
  double d2_gain_db = 0.0, test_to_ref_gain_db = 0.0;
};
GapDrop decodedWithAndWithoutGaps(const SurfelSet& input, const std::vector<uint8_t>& file, DecompressOptions options) {
  GapDrop g;
  Result<DecodedSurface> dropped = decompress(file.data(), file.size(), options, &g.dropped);
  options.keep_gaps = true;
  Result<DecodedSurface> kept = decompress(file.data(), file.size(), options, &g.kept);
  EXPECT_TRUE(dropped.ok() && kept.ok());
  if (!dropped.ok() || !kept.ok()) return g;
  g.kept_surfels = kept->surfels.size();
  EXPECT_EQ(g.kept.gap_vertices, 0u);
  EXPECT_EQ(dropped->surfels.size() + g.dropped.gap_vertices, g.kept_surfels);
  Result<PointMetrics> with_gaps = pointMetrics(input, kept->surfels), without_gaps = pointMetrics(input, dropped->surfels);
  EXPECT_TRUE(with_gaps.ok() && without_gaps.ok());
  if (!with_gaps.ok() || !without_gaps.ok()) return g;
  g.d2_gain_db = without_gaps->d2_psnr - with_gaps->d2_psnr;
  g.test_to_ref_gain_db = without_gaps->d2_psnr_test_to_ref - with_gaps->d2_psnr_test_to_ref;
  return g;
}

TEST(Codec, RefiningDropsTheNewVerticesOnEdgesThatSpanAGap) {
  // The bunny's map crushes its ears: grid edges span them, and their new vertices lie off the
  // surface. Dropped, the decoded-to-input D2 rises by dB; kept (keep_gaps), all are there.
  const std::optional<SurfelSet> bunny = sharedBunny();
  if (!bunny) GTEST_SKIP() << "no shared data at " << SURFELWAVE_SHARED_DATA;
  CompressOptions compress_options;
  compress_options.bits_per_surfel = 4.0;
  compress_options.level_offset = -1;  // level 4: 2562 vertices for 3485 surfels
  Result<std::vector<uint8_t>> file = compress(*bunny, compress_options);
  ASSERT_TRUE(file.ok()) << file.status().toString();
  DecompressOptions options;
  options.level = 5;
  const GapDrop gaps = decodedWithAndWithoutGaps(*bunny, *file, options);
  EXPECT_GT(gaps.dropped.gap_vertices, 100u);
  EXPECT_LT(gaps.dropped.gap_vertices, gaps.kept_surfels / 5);
  EXPECT_GT(gaps.test_to_ref_gain_db, 3.0);
  EXPECT_GT(gaps.d2_gain_db, 3.0);
}

TEST(Codec, UncodedVerticesOnEdgesThatSpanAGapAreDroppedAtLowRates) {
  // On the coded level itself: at 0.5 bpp most of the finest band's vertices on the edges across
  // the crushed ears have no detail yet and sit at the butterfly's prediction, off the surface;
  // they are dropped. At 4 bpp those vertices are coded and all are kept.
  const std::optional<SurfelSet> bunny = sharedBunny();
  if (!bunny) GTEST_SKIP() << "no shared data at " << SURFELWAVE_SHARED_DATA;
  CompressOptions compress_options;
  compress_options.level_offset = 0;  // level 5: 10242 vertices for 3485 surfels
  compress_options.refine_hint = false;
  DecompressReport report;
  DecompressOptions options;
  compress_options.bits_per_surfel = 4.0;
  Result<std::vector<uint8_t>> rich = compress(*bunny, compress_options);
  ASSERT_TRUE(rich.ok()) << rich.status().toString();
  ASSERT_TRUE(decompress(rich->data(), rich->size(), options, &report).ok());
  EXPECT_EQ(report.level, 5);
  EXPECT_EQ(report.gap_vertices, 0u);
  compress_options.bits_per_surfel = 0.5;
  Result<std::vector<uint8_t>> poor = compress(*bunny, compress_options);
  ASSERT_TRUE(poor.ok()) << poor.status().toString();
  const GapDrop gaps = decodedWithAndWithoutGaps(*bunny, *poor, options);
  EXPECT_EQ(gaps.dropped.level, 5);
  EXPECT_GT(gaps.dropped.gap_vertices, 300u);
  EXPECT_GT(gaps.test_to_ref_gain_db, 1.0);
  EXPECT_GT(gaps.d2_gain_db, 1.0);
}

TEST(Codec, DecodedSplatsFollowTheSurfaceWhereGridTrianglesSpanACrushedPart) {
  // The bunny's map crushes its ears: there the grid triangles join points across the ear, and
  // their normals stand across the surface. Fitted to the nearest decoded points (the default),
  // the normals agree with the input's; the positions are the same either way.
  const std::optional<SurfelSet> bunny = sharedBunny();
  if (!bunny) GTEST_SKIP() << "no shared data at " << SURFELWAVE_SHARED_DATA;
  CompressOptions compress_options;
  compress_options.bits_per_surfel = 4.0;
  compress_options.refine_hint = false;  // the coded grid's own vertices
  Result<std::vector<uint8_t>> file = compress(*bunny, compress_options);
  ASSERT_TRUE(file.ok()) << file.status().toString();
  DecompressOptions options;
  Result<DecodedSurface> fitted = decompress(file->data(), file->size(), options);
  options.mesh_splats = true;
  Result<DecodedSurface> meshed = decompress(file->data(), file->size(), options);
  ASSERT_TRUE(fitted.ok() && meshed.ok());
  ASSERT_EQ(fitted->surfels.position, meshed->surfels.position);
  // The fraction of decoded surfels whose normal is more than 30 degrees off the nearest input
  // surfel's.
  auto misaligned = [&](const SurfelSet& decoded) {
    std::size_t off = 0, k = 0;
    forEachNearest(decoded, *bunny, [&](const Eigen::Vector3d&, uint32_t index) {
      if (std::abs(decoded.normal[k++].dot(bunny->normal[index])) < std::cos(M_PI / 6.0)) ++off;
    });
    return double(off) / double(decoded.size());
  };
  const double fitted_off = misaligned(fitted->surfels), meshed_off = misaligned(meshed->surfels);
  EXPECT_LT(fitted_off, 0.6 * meshed_off) << fitted_off << " against " << meshed_off;
  for (std::size_t i = 0; i < fitted->surfels.size(); ++i) {
    EXPECT_GE(fitted->surfels.normal[i].dot(meshed->surfels.normal[i]), 0.0) << i;  // on the mesh normal's side
    EXPECT_LE(fitted->surfels.radius[i], meshed->surfels.radius[i]) << i;
  }
}

TEST(Codec, TheRefinementHintIsSetWhereTheRefinedSurfaceScoresLowerAndChangesNothingElse) {
  // At a low rate the bunny's coded grid is coarse and smooth, and refining it one level adds
  // points that follow it: the encoder sets the hint, and the decoder outputs that level.
  const std::optional<SurfelSet> bunny = sharedBunny();
  if (!bunny) GTEST_SKIP() << "no shared data at " << SURFELWAVE_SHARED_DATA;
  CompressOptions options;
  options.bits_per_surfel = 1.0;
  CompressReport hinted_report, plain_report;
  Result<std::vector<uint8_t>> hinted = compress(*bunny, options, &hinted_report);
  options.refine_hint = false;
  Result<std::vector<uint8_t>> plain = compress(*bunny, options, &plain_report);
  ASSERT_TRUE(hinted.ok() && plain.ok());
  ASSERT_TRUE(hinted_report.refine);
  EXPECT_FALSE(plain_report.refine);
  ASSERT_EQ(hinted->size(), plain->size());
  EXPECT_EQ((*hinted)[4], 2);  // format 2.0
  EXPECT_EQ(headerFlags(*hinted) & 128, 128);
  EXPECT_EQ(headerFlags(*plain) & 128, 0);
  // The header's flags byte, version and checksum aside, the files are the same.
  std::size_t differing = 0;
  for (std::size_t i = 0; i < hinted->size(); ++i) differing += (*hinted)[i] != (*plain)[i];
  EXPECT_LE(differing, 6u);
  DecompressReport hinted_decode, plain_decode;
  Result<DecodedSurface> refined = decompress(hinted->data(), hinted->size(), {}, &hinted_decode);
  Result<DecodedSurface> coded = decompress(plain->data(), plain->size(), {}, &plain_decode);
  ASSERT_TRUE(refined.ok() && coded.ok());
  EXPECT_EQ(hinted_decode.level, hinted_report.level + 1);
  EXPECT_EQ(plain_decode.level, plain_report.level);
  DecompressOptions at_coded_level;
  at_coded_level.level = hinted_report.level;
  Result<DecodedSurface> hinted_at_coded = decompress(hinted->data(), hinted->size(), at_coded_level);
  ASSERT_TRUE(hinted_at_coded.ok());
  EXPECT_EQ(hinted_at_coded->surfels.position, coded->surfels.position);
  // The level search's score, 2 ln E_RMS + ln D2 MSE, is lower for the refined surface.
  auto score = [&](const SurfelSet& decoded) {
    Result<MlsError> e = mlsError(*bunny, decoded);
    Result<PointMetrics> m = pointMetrics(*bunny, decoded);
    EXPECT_TRUE(e.ok() && m.ok());
    return 2.0 * std::log(e->e_rms) - std::log(10.0) / 10.0 * m->d2_psnr;
  };
  EXPECT_LT(score(refined->surfels), score(coded->surfels));
}

TEST(Codec, ASingularChannelBasisIsACorruptStream) {
  // No encoder writes a singular KLT basis; with valid checksums the decoder refuses it instead of
  // putting out non-finite points. (Joint colour, a version-1 file: version 2.0 stores rotations.)
  CompressOptions options;
  options.bytes = 300;
  options.joint_color = true;
  options.level_offset = 0;
  Result<std::vector<uint8_t>> file = compress(blob(), options);
  ASSERT_TRUE(file.ok()) << file.status().toString();
  Result<ContainerView> view = readContainer(file->data(), file->size());
  ASSERT_TRUE(view.ok());
  ContainerHeader header = view->header;
  header.klt_basis.assign(header.klt_basis.size(), 0);
  const std::vector<uint8_t> singular = writeContainer(header, view->stream, view->stream_available);
  Result<DecodedSurface> refused = decompress(singular.data(), singular.size());
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), ErrorCode::kCorruptStream);
  EXPECT_NE(refused.status().message().find("singular"), std::string::npos) << refused.status().message();
}

// The blob with a cap cut away (z above 0.6 of its height): an open surface with one hole.
SurfelSet openBlob() {
  const SurfelSet& closed = blob();
  double lo = closed.position[0].z(), hi = lo;
  for (const auto& p : closed.position) {
    lo = std::min(lo, p.z());
    hi = std::max(hi, p.z());
  }
  const double cut = lo + 0.8 * (hi - lo);
  SurfelSet open;
  for (std::size_t i = 0; i < closed.size(); ++i)
    if (closed.position[i].z() < cut) {
      open.position.push_back(closed.position[i]);
      open.normal.push_back(closed.normal[i]);
      open.radius.push_back(closed.radius[i]);
    }
  return open;
}

// The largest distance from a decoded point to the nearest input point, in d_bb units.
double farthestDecoded(const SurfelSet& input, const SurfelSet& decoded) {
  double worst = 0.0;
  forEachNearest(decoded, input, [&](const Eigen::Vector3d& p, uint32_t index) {
    worst = std::max(worst, (p - input.position[index]).norm());
  });
  return worst / diagonal(input);
}

TEST(Codec, AHoleIsTrimmedByTheMaskAndAClosedSurfaceSendsNone) {
  const SurfelSet open = openBlob();
  CompressOptions options;
  options.bytes = 3000;
  options.level_offset = 0;  // both files on one grid
  options.drop_outliers = false;  // it would drop the untrimmed grid's far vertices too
  CompressReport with, without;
  Result<std::vector<uint8_t>> trimmed = compress(open, options, &with);
  ASSERT_TRUE(trimmed.ok()) << trimmed.status().toString();
  options.trim_holes = false;
  Result<std::vector<uint8_t>> untrimmed = compress(open, options, &without);
  ASSERT_TRUE(untrimmed.ok());
  EXPECT_GT(with.trimmed_vertices, 0u);
  EXPECT_GT(with.trim_mask_bytes, 0u);
  EXPECT_LT(with.trim_mask_bytes, 60u);
  EXPECT_EQ(without.trimmed_vertices, 0u);
  EXPECT_EQ(trimmed->size(), 3000u);
  EXPECT_EQ(headerFlags(*trimmed) & kFlagTrimMaskForTests, kFlagTrimMaskForTests);
  const DecodedSurface a = decoded(*trimmed), b = decoded(*untrimmed);
  EXPECT_EQ(a.surfels.size() + with.trimmed_vertices, Icosphere::vertexCount(with.level));
  EXPECT_EQ(b.surfels.size(), Icosphere::vertexCount(with.level));
  for (const auto& t : a.mesh.triangles)
    for (uint32_t k : t) ASSERT_LT(k, a.mesh.vertices.size());
  // The untrimmed grid spans the hole with invented surface far from every input point.
  const double far_with = farthestDecoded(open, a.surfels), far_without = farthestDecoded(open, b.surfels);
  EXPECT_GT(far_without, 0.05);
  // The mask drops the vertices farther than trim_factor radii from every surfel: no kept one lies
  // farther than that from the input (here 0.056 d_bb against 0.076), and the untrimmed grid's do.
  const double criterion =
      options.trim_factor * *std::max_element(open.radius.begin(), open.radius.end()) / diagonal(open);
  EXPECT_LT(far_with, criterion);
  EXPECT_GT(far_without, criterion);
  EXPECT_LT(directedRms(a.surfels, open), directedRms(b.surfels, open));

  CompressReport closed;
  CompressOptions at_3000;
  at_3000.bytes = 3000;
  Result<std::vector<uint8_t>> whole = compress(blob(), at_3000, &closed);
  ASSERT_TRUE(whole.ok());
  EXPECT_EQ(closed.trimmed_vertices, 0u);
  EXPECT_EQ(headerFlags(*whole) & kFlagTrimMaskForTests, 0);
}

// A large file's hole mask at level J is deferred behind J − 2's (version 1.7): a prefix before the
// deferred masks trims with the coarse mask, the whole file with the fine one.
TEST(Codec, AFineHoleMaskIsDeferredBehindACoarseOne) {
  const SurfelSet open = openBlob();
  CompressOptions options;
  options.bytes = 24000;
  options.level_offset = 0;
  options.drop_outliers = false;
  CompressReport report;
  Result<std::vector<uint8_t>> file = compress(open, options, &report);
  ASSERT_TRUE(file.ok()) << file.status().toString();
  constexpr uint8_t kDeferredTrimFlag = 64, kDeferredFlag = 32;  // docs/FORMAT.md: the header's flags
  ASSERT_EQ(headerFlags(*file) & (kFlagTrimMaskForTests | kDeferredFlag | kDeferredTrimFlag),
            kFlagTrimMaskForTests | kDeferredFlag | kDeferredTrimFlag);
  EXPECT_EQ((*file)[4], 2);
  const std::size_t vertices = Icosphere::vertexCount(report.level);
  const std::size_t header = headerSize(*file);
  // Stream: the coarse mask block (size, level J − 2, flags), then P (u32) and P coefficient bytes.
  const std::size_t coarse_size = (*file)[header];
  ASSERT_LT(coarse_size, 0x80u);
  EXPECT_EQ((*file)[header + 1] & 0x7F, report.level - 2);
  const std::size_t p_at = header + 2 + coarse_size;
  uint32_t p = 0;
  std::memcpy(&p, file->data() + p_at, 4);
  ASSERT_GT(p, 16u);
  const std::size_t fine_at = p_at + 4 + p;  // the refined mask block: size, level J, flags
  EXPECT_EQ((*file)[fine_at + 1] & 0x7F, report.level);
  EXPECT_LT(coarse_size, std::size_t((*file)[fine_at]));

  DecompressReport whole_report, prefix_report;
  DecompressOptions whole_options;
  Result<DecodedSurface> whole = decompress(file->data(), file->size(), whole_options, &whole_report);
  ASSERT_TRUE(whole.ok()) << whole.status().toString();
  EXPECT_FALSE(whole_report.masks_cut);
  EXPECT_EQ(whole_report.hole_mask_level, report.level);
  EXPECT_TRUE(whole_report.hole_mask_deferred);
  EXPECT_EQ(whole_report.trimmed_vertices, report.trimmed_vertices);
  EXPECT_EQ(whole->surfels.size() + report.trimmed_vertices, vertices);
  DecompressOptions prefix_options;
  prefix_options.max_bytes = p_at + 4 + p / 2;
  Result<DecodedSurface> prefix = decompress(file->data(), file->size(), prefix_options, &prefix_report);
  ASSERT_TRUE(prefix.ok()) << prefix.status().toString();
  EXPECT_TRUE(prefix_report.masks_cut);
  EXPECT_EQ(prefix_report.hole_mask_level, report.level - 2);
  EXPECT_FALSE(prefix_report.hole_mask_deferred);
  EXPECT_GT(prefix_report.trimmed_vertices, 0u);
  EXPECT_NE(prefix_report.trimmed_vertices, report.trimmed_vertices);
  EXPECT_EQ(prefix->surfels.size() + prefix_report.trimmed_vertices + prefix_report.gap_vertices, vertices);
  const double criterion =
      options.trim_factor * *std::max_element(open.radius.begin(), open.radius.end()) / diagonal(open);
  EXPECT_LT(farthestDecoded(open, whole->surfels), criterion);
  // A refined mask no finer than the first is refused.
  std::vector<uint8_t> corrupt = *file;
  corrupt[fine_at + 1] = uint8_t((corrupt[fine_at + 1] & 0x80) | (report.level - 2));
  Result<DecodedSurface> refused = decompress(corrupt.data(), corrupt.size() - 1, whole_options);  // cut: no CRC check
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("not finer than the hole mask's"), std::string::npos) << refused.status().message();
}

// A hole mask dearer than 1/256 of the budget is deferred alone: a prefix before it trims nothing.
TEST(Codec, AHoleMaskTooDearForTheStreamsStartIsDeferredAlone) {
  const SurfelSet open = openBlob();
  CompressOptions options;
  options.bytes = 400;  // a 2-byte mask (4 with its size and level) against 1/256 of 322 bytes
  options.level_offset = 0;
  options.drop_outliers = false;
  CompressReport report;
  Result<std::vector<uint8_t>> file = compress(open, options, &report);
  ASSERT_TRUE(file.ok()) << file.status().toString();
  const std::size_t header = headerSize(*file);
  ASSERT_GT((report.trim_mask_bytes - 2) * 256, options.bytes - header);
  constexpr uint8_t kDeferredTrimFlag = 64, kDeferredFlag = 32;
  EXPECT_EQ(headerFlags(*file) & (kFlagTrimMaskForTests | kDeferredFlag | kDeferredTrimFlag), kDeferredFlag | kDeferredTrimFlag);
  uint32_t p = 0;
  std::memcpy(&p, file->data() + header, 4);  // the stream starts with P: no mask before it
  ASSERT_GT(p, 8u);
  DecompressOptions whole_options, prefix_options;
  prefix_options.max_bytes = header + 4 + p / 2;
  DecompressReport whole_report, prefix_report;
  Result<DecodedSurface> whole = decompress(file->data(), file->size(), whole_options, &whole_report);
  Result<DecodedSurface> prefix = decompress(file->data(), file->size(), prefix_options, &prefix_report);
  ASSERT_TRUE(whole.ok() && prefix.ok());
  EXPECT_GE(whole_report.hole_mask_level, report.level - 2);
  EXPECT_LE(whole_report.hole_mask_level, report.level);
  EXPECT_TRUE(whole_report.hole_mask_deferred);
  EXPECT_EQ(whole_report.trimmed_vertices, report.trimmed_vertices);
  EXPECT_GT(report.trimmed_vertices, 0u);
  EXPECT_TRUE(prefix_report.masks_cut);
  EXPECT_EQ(prefix_report.hole_mask_level, -1);
  EXPECT_EQ(prefix_report.trimmed_vertices, 0u);
  EXPECT_EQ(prefix->surfels.size() + prefix_report.gap_vertices, Icosphere::vertexCount(report.level));
}

// E_RMS² · D2 MSE of the decoded file: what the automatic level minimises.
double levelScore(const SurfelSet& input, const std::vector<uint8_t>& file) {
  const DecodedSurface out = decoded(file);
  Result<MlsError> e = mlsError(input, out.surfels);
  Result<PointMetrics> m = pointMetrics(input, out.surfels);
  EXPECT_TRUE(e.ok() && m.ok());
  return e->e_rms * e->e_rms * std::max(m->ref_to_test.d2_mse, m->test_to_ref.d2_mse);
}

// What the level search minimises: the score's log plus kLevelSearchStep per level.
double levelKey(const SurfelSet& input, const std::vector<uint8_t>& file, int level) {
  return std::log(levelScore(input, file)) + kLevelSearchStep * level;
}
constexpr double kKeyRounding = 1e-9;  // the codec sums 2 ln E + ln MSE, the test takes ln(E² MSE)

// The blob's 3000 surfels: J = 5; J + 1 (40962 vertices) is over 8 per surfel, so J − 1 and
// J − 2 are the other candidates.
TEST(Codec, TheAutomaticLevelKeepsTheBestOfItsCandidates) {
  for (std::size_t bytes : {400, 2400}) {
    CompressOptions options;
    options.bytes = bytes;
    options.color = false;
    options.area_warp = 0.0;  // the warp's own trial: AutomaticLevelWeighsTheAreaWarpOnTheBaseGrid
    options.refine_hint = false;  // the refined candidates: TheLevelSearchComparesTheRefinedOutputsOfCoarserLevels
    CompressReport report;
    Result<std::vector<uint8_t>> automatic = compress(blob(), options, &report);
    ASSERT_TRUE(automatic.ok()) << automatic.status().toString();
    EXPECT_EQ(report.level_trials, 3) << bytes;
    EXPECT_TRUE(report.level >= 3 && report.level <= 5) << report.level;
    EXPECT_EQ(decoded(*automatic).surfels.size(), Icosphere::vertexCount(report.level));
    double best = std::numeric_limits<double>::infinity();
    for (int offset : {-2, -1, 0}) {
      options.level_offset = offset;
      CompressReport fixed_report;
      Result<std::vector<uint8_t>> fixed = compress(blob(), options, &fixed_report);
      ASSERT_TRUE(fixed.ok());
      EXPECT_EQ(fixed_report.level_trials, 0);
      if (fixed_report.level == report.level) {
        EXPECT_EQ(*fixed, *automatic) << bytes << " " << offset;
      }
      best = std::min(best, levelKey(blob(), *fixed, fixed_report.level));
    }
    EXPECT_NEAR(levelKey(blob(), *automatic, report.level), best, kKeyRounding) << bytes;
  }
}

// The blob's geometry alone at `bytes`, the search scoring by `optimize`, the area warp off.
CompressOptions geometrySearch(std::size_t bytes, Optimize optimize) {
  CompressOptions options;
  options.bytes = bytes;
  options.color = false;
  options.area_warp = 0.0;
  options.optimize = optimize;
  return options;
}

// What the level search scores `out` by (surfaceScore): 2 ln D2 MSE, 4 ln E_RMS, or their mean.
double searchScore(const SurfelSet& input, const SurfelSet& out, Optimize optimize) {
  Result<PointMetrics> m = pointMetrics(input, out);
  Result<MlsError> e = mlsError(input, out);
  EXPECT_TRUE(m.ok() && e.ok());
  const double d2_term = std::log(std::max(m->ref_to_test.d2_mse, m->test_to_ref.d2_mse));
  return optimize == Optimize::kD2     ? 2.0 * d2_term
         : optimize == Optimize::kErms ? 4.0 * std::log(e->e_rms)
                                       : 2.0 * std::log(e->e_rms) + d2_term;
}
double searchScore(const SurfelSet& out, Optimize optimize) { return searchScore(blob(), out, optimize); }

// Optimising one measure alone (CompressOptions::optimize), the search keeps the candidate with
// the lowest 2 ln D2 MSE (or 4 ln E_RMS) + kLevelSearchStep · level; for D2 it codes every level
// from J down to 1. At the low rate D2 takes a grid coarser than J − 2 (the balanced search
// cannot), at a cost in E_RMS.
TEST(Codec, OptimizingOneMeasureKeepsTheBestCandidateForIt) {
  for (std::size_t bytes : {100, 2400}) {
    for (Optimize optimize : {Optimize::kD2, Optimize::kErms}) {
      const bool d2 = optimize == Optimize::kD2;
      CompressOptions options = geometrySearch(bytes, optimize);
      options.refine_hint = false;
      CompressReport report;
      Result<std::vector<uint8_t>> automatic = compress(blob(), options, &report);
      ASSERT_TRUE(automatic.ok()) << automatic.status().toString();
      EXPECT_EQ(report.level_trials, d2 ? 5 : 3) << bytes;
      double best = std::numeric_limits<double>::infinity();
      std::vector<uint8_t> best_file;
      for (int offset = d2 ? -4 : -2; offset <= 0; ++offset) {
        options.level_offset = offset;
        Result<std::vector<uint8_t>> fixed = compress(blob(), options);
        ASSERT_TRUE(fixed.ok());
        const double key = searchScore(decoded(*fixed).surfels, optimize) + kLevelSearchStep * (5 + offset);
        if (key < best) {
          best = key;
          best_file = std::move(*fixed);
        }
      }
      EXPECT_EQ(*automatic, best_file) << bytes << " " << d2;
      if (d2 && bytes == 100) EXPECT_LT(report.level, 3);
    }
  }
}

// With the refinement hint on, the level search also scores each level below J as the hint would
// put it out (one level finer), and keeps the lower key of two candidates: its best file by the
// coded outputs, with the hint where that scores lower (as before), and the best refined file below J.
TEST(Codec, TheLevelSearchComparesTheRefinedOutputsOfCoarserLevels) {
  int refined_wins = 0;
  for (std::size_t bytes : {200, 1200}) {
    for (Optimize optimize : {Optimize::kBalanced, Optimize::kD2, Optimize::kErms}) {
      const bool d2 = optimize == Optimize::kD2;
      CompressOptions options = geometrySearch(bytes, optimize);
      CompressReport report;
      Result<std::vector<uint8_t>> automatic = compress(blob(), options, &report);
      ASSERT_TRUE(automatic.ok()) << automatic.status().toString();
      auto score = [&](const SurfelSet& out) { return searchScore(out, optimize); };
      struct Candidate {
        double key = std::numeric_limits<double>::infinity();
        int level = 0;
        double coded_key = 0.0, refined_key = 0.0;
        SurfelSet coded, refined;
      } plain, refined;  // the best by its coded output; the best below J refined
      options.refine_hint = false;
      for (int offset = d2 ? -4 : -2; offset <= 0; ++offset) {  // J + 1 has more than 8 vertices a surfel
        options.level_offset = offset;
        const int level = 5 + offset;
        Result<std::vector<uint8_t>> fixed = compress(blob(), options);
        ASSERT_TRUE(fixed.ok());
        DecompressOptions finer;
        finer.level = level + 1;
        Result<DecodedSurface> finer_out = decompress(fixed->data(), fixed->size(), finer);
        ASSERT_TRUE(finer_out.ok());
        Candidate c;
        c.level = level;
        c.coded = decoded(*fixed).surfels;
        c.refined = finer_out->surfels;
        c.coded_key = score(c.coded) + kLevelSearchStep * level;
        c.refined_key = score(c.refined) + kLevelSearchStep * level;
        if (c.coded_key < plain.key) plain = c, plain.key = c.coded_key;
        if (offset < 0 && c.refined_key < refined.key) refined = c, refined.key = c.refined_key;
      }
      const bool hint = plain.refined_key < plain.coded_key;
      const double plain_key = std::min(plain.coded_key, plain.refined_key);
      const bool alternative = refined.key < plain_key;
      const int mode = int(optimize);
      EXPECT_EQ(report.level, alternative ? refined.level : plain.level) << bytes << " " << mode;
      EXPECT_EQ(report.refine, alternative || hint) << bytes << " " << mode;
      const SurfelSet& expected = alternative ? refined.refined : hint ? plain.refined : plain.coded;
      EXPECT_TRUE(decoded(*automatic).surfels.position == expected.position) << bytes << " " << mode;
      refined_wins += alternative && refined.level != plain.level;
    }
  }
  EXPECT_GT(refined_wins, 0);  // a coarser refined file beats the search's best and its hint
}

// The cell fit (CompressOptions::fit_cells) moves each grid vertex onto the least-squares plane of
// the surfels nearest to it. Coded nearly losslessly on the blob's levels 3, 4 and 5 (about 4.7,
// 1.2 and 0.3 surfels per vertex), it lowers D2 from the reference to the decoded surface along the
// reference's normals (pc_error's D2) by far and the symmetric D2 too, and leaves E_RMS about as it
// was. Under colour on a finer grid, where the decoder refines the geometry, no vertex is moved.
TEST(Codec, FittingTheVerticesToTheirCellsLowersD2) {
  for (int offset : {-2, -1, 0}) {
    CompressOptions options;
    options.bytes = 20000;
    options.color = false;
    options.level_offset = offset;
    CompressReport fitted_report, plain_report;
    Result<std::vector<uint8_t>> fitted = compress(blob(), options, &fitted_report);
    options.fit_cells = false;
    Result<std::vector<uint8_t>> plain = compress(blob(), options, &plain_report);
    ASSERT_TRUE(fitted.ok() && plain.ok());
    ASSERT_EQ(fitted_report.level, 5 + offset);
    EXPECT_EQ(plain_report.level, fitted_report.level);
    const std::size_t vertices = Icosphere::vertexCount(fitted_report.level);
    EXPECT_GT(fitted_report.cell_fit_vertices, std::min(vertices, blob().size()) * 3 / 4) << offset;
    EXPECT_LE(fitted_report.cell_fit_vertices, std::min(vertices, blob().size())) << offset;
    EXPECT_GT(fitted_report.cell_fit_shift_dbb, 0.0);
    EXPECT_EQ(plain_report.cell_fit_vertices, 0u);
    const DecodedSurface a = decoded(*fitted), b = decoded(*plain);
    ASSERT_EQ(a.surfels.size(), b.surfels.size());
    Result<PointMetrics> fitted_d2 = pointMetrics(blob(), a.surfels), plain_d2 = pointMetrics(blob(), b.surfels);
    Result<MlsError> fitted_e = mlsError(blob(), a.surfels), plain_e = mlsError(blob(), b.surfels);
    ASSERT_TRUE(fitted_d2.ok() && plain_d2.ok() && fitted_e.ok() && plain_e.ok());
    EXPECT_GT(fitted_d2->d2_psnr_ref_to_test, plain_d2->d2_psnr_ref_to_test + 3.0) << offset;  // 3.9 to 35 dB
    EXPECT_GT(fitted_d2->d2_psnr, plain_d2->d2_psnr + 0.2) << offset;                          // 0.28 to 0.83 dB
    EXPECT_NEAR(fitted_e->e_rms / plain_e->e_rms, 1.0, 0.02) << offset;                        // −0.5 to +0.8 %
  }
  CompressOptions options;
  options.bytes = 20000;
  options.level_offset = -2;
  options.color_level_offset = 2;
  CompressReport report;
  ASSERT_TRUE(compress(blob(), options, &report).ok());
  EXPECT_TRUE(report.split_color);
  EXPECT_EQ(report.level, 3);
  EXPECT_EQ(report.cell_fit_vertices, 0u);
}

// The score is not unimodal in the level, so the search codes J − 2 even where J − 1 scores worse
// than J: with a cap of a radian or more crushed, the blob's J − 1 grid spans the cap with a few long edges
// that J − 2's coarser grid does not try to follow (the bunny's ears at 0.17 bpp do the same).
TEST(Codec, TheSearchFindsJMinus2WhereJMinus1LosesToJ) {
  for (const auto& [radians, bytes] : {std::pair<double, std::size_t>{1.0, 150}, {1.3, 220}}) {
    CompressOptions options;
    options.bytes = bytes;
    options.color = false;
    options.area_warp = 0.0;
    options.refine_hint = false;  // compared with fixed-level files, which never carry it
    options.sphere = crushedCapMap(blob(), radians);
    std::array<double, 3> key{};  // at offsets −2, −1, 0
    std::array<std::vector<uint8_t>, 3> fixed;
    for (int offset : {-2, -1, 0}) {
      options.level_offset = offset;
      CompressReport report;
      Result<std::vector<uint8_t>> file = compress(blob(), options, &report);
      ASSERT_TRUE(file.ok()) << file.status().toString();
      EXPECT_EQ(report.level, 5 + offset);
      key[std::size_t(offset + 2)] = levelKey(blob(), *file, report.level);
      fixed[std::size_t(offset + 2)] = std::move(*file);
    }
    // The scenario: J − 1 loses to J, and J − 2 beats both, each by a margin.
    EXPECT_GT(key[1], key[2] + 0.1) << bytes;
    EXPECT_LT(key[0], key[2] - 0.3) << bytes;
    options.level_offset.reset();
    CompressReport report;
    Result<std::vector<uint8_t>> automatic = compress(blob(), options, &report);
    ASSERT_TRUE(automatic.ok()) << automatic.status().toString();
    EXPECT_EQ(report.level, 3) << bytes;
    EXPECT_EQ(report.level_trials, 3) << bytes;
    EXPECT_EQ(*automatic, fixed[0]) << bytes;
  }
}

// With the area warp on (the default), the search codes the J grid on the warped map and on the
// map as it is, keeps the better and goes on with it; when a coarser level wins, the other map is
// tried on it too. The file scores no worse than either J file, nor (on the coarser level) than
// that level's file on either map.
TEST(Codec, AutomaticLevelWeighsTheAreaWarpOnTheBaseGrid) {
  for (std::size_t bytes : {400, 2400}) {
    CompressOptions options;
    options.bytes = bytes;
    options.color = false;
    options.refine_hint = false;  // the refined candidates: TheLevelSearchComparesTheRefinedOutputsOfCoarserLevels
    CompressReport report;
    Result<std::vector<uint8_t>> automatic = compress(blob(), options, &report);
    ASSERT_TRUE(automatic.ok()) << automatic.status().toString();
    EXPECT_GT(report.area_warp_steps, 0);
    CompressOptions own = options;
    options.level_offset = 0;
    CompressReport warped_report, plain_report;
    Result<std::vector<uint8_t>> warped = compress(blob(), options, &warped_report);
    options.area_warp = 0.0;
    Result<std::vector<uint8_t>> plain = compress(blob(), options, &plain_report);
    ASSERT_TRUE(warped.ok() && plain.ok());
    own.level_offset = report.level - warped_report.level;  // the level that won, on either map
    Result<std::vector<uint8_t>> own_warped = compress(blob(), own);
    own.area_warp = 0.0;
    Result<std::vector<uint8_t>> own_plain = compress(blob(), own);
    ASSERT_TRUE(own_warped.ok() && own_plain.ok());
    EXPECT_EQ(*automatic, report.area_warp_used ? *own_warped : *own_plain) << bytes;
    if (report.level < warped_report.level) {
      EXPECT_LE(levelScore(blob(), *automatic), std::min(levelScore(blob(), *own_warped), levelScore(blob(), *own_plain)))
          << bytes;
    }
    EXPECT_TRUE(warped_report.area_warp_used);
    EXPECT_FALSE(plain_report.area_warp_used);
    const double warped_score = levelScore(blob(), *warped), plain_score = levelScore(blob(), *plain);
    EXPECT_LE(levelKey(blob(), *automatic, report.level),
              std::min(levelKey(blob(), *warped, warped_report.level), levelKey(blob(), *plain, plain_report.level)) +
                  kKeyRounding)
        << bytes;
    if (report.level < warped_report.level) {
      EXPECT_EQ(report.level_trials, 5) << bytes;  // J twice, J − 1, J − 2, the other map on the winner
    } else {
      EXPECT_EQ(report.area_warp_used, warped_score <= plain_score) << bytes;
    }
  }
}

// The area warp is judged on the J grid; where a level below J wins refined (the hint's output),
// the other map is tried on that level too. On an ellipsoid of 1500 surfels (J = 4) at 375 bytes,
// scored by E_RMS, level 3 refined wins on the warped map, which the search had not tried there.
// The file scores no worse than that level's file on either map, decoded one level finer.
TEST(Codec, ARefinedCoarserWinnerHasTriedBothMaps) {
  Result<Mesh> mesh = generateMesh("ellipsoid", 160);
  ASSERT_TRUE(mesh.ok());
  Result<SurfelSet> input = surfelize(*mesh, {.count = 1500, .seed = 1});
  ASSERT_TRUE(input.ok());
  CompressOptions options;
  options.bytes = 375;
  options.color = false;
  options.optimize = Optimize::kErms;
  CompressReport report;
  Result<std::vector<uint8_t>> automatic = compress(*input, options, &report);
  ASSERT_TRUE(automatic.ok()) << automatic.status().toString();
  EXPECT_EQ(report.level, 3);
  EXPECT_TRUE(report.refine);
  EXPECT_TRUE(report.area_warp_used);
  const double automatic_score = searchScore(*input, decoded(*automatic).surfels, options.optimize);
  options.refine_hint = false;
  options.level_offset = -1;
  for (double warp : {CompressOptions{}.area_warp, 0.0}) {
    options.area_warp = warp;
    Result<std::vector<uint8_t>> fixed = compress(*input, options);
    ASSERT_TRUE(fixed.ok());
    DecompressOptions finer;
    finer.level = 4;
    Result<DecodedSurface> out = decompress(fixed->data(), fixed->size(), finer);
    ASSERT_TRUE(out.ok());
    const double score = searchScore(*input, out->surfels, options.optimize);
    EXPECT_LE(automatic_score, score + kKeyRounding) << "warp " << warp;
    if (warp > 0.0) EXPECT_TRUE(out->surfels.position == decoded(*automatic).surfels.position);  // that file, refined
  }
}

// Where J + 1 wins the search, J refined (J's own hint, which compress scores for the winner only)
// is a candidate too. Scored by E_RMS the shared lion (8356 surfels, J = 5) at 2089 bytes took
// level 6 before, where level 5 refined scores better: its key is below J + 1's, decoded at its
// level or refined.
TEST(Codec, TheLevelThatJPlusOneBeatIsScoredRefinedToo) {
  const std::optional<SurfelSet> lion = sharedModel("lion/lion.off");
  if (!lion) GTEST_SKIP() << "no shared data at " << SURFELWAVE_SHARED_DATA;
  CompressOptions options;
  options.bytes = 2089;
  options.optimize = Optimize::kErms;
  CompressReport report;
  Result<std::vector<uint8_t>> automatic = compress(*lion, options, &report);
  ASSERT_TRUE(automatic.ok()) << automatic.status().toString();
  EXPECT_EQ(report.level, 5);
  EXPECT_TRUE(report.refine);
  const double automatic_key = searchScore(*lion, decoded(*automatic).surfels, options.optimize) + kLevelSearchStep * 5;
  options.level_offset = 1;
  Result<std::vector<uint8_t>> finer = compress(*lion, options);
  ASSERT_TRUE(finer.ok());
  DecompressOptions refined;
  refined.level = 7;
  Result<DecodedSurface> finer_refined = decompress(finer->data(), finer->size(), refined);
  ASSERT_TRUE(finer_refined.ok());
  const DecodedSurface finer_coded = decoded(*finer);
  for (const SurfelSet* out : {&finer_coded.surfels, static_cast<const SurfelSet*>(&finer_refined->surfels)})
    EXPECT_LT(automatic_key, searchScore(*lion, *out, options.optimize) + kLevelSearchStep * 6);
}

// Optimising one measure alone, J + 1 is coded on both maps. Scored by E_RMS, the shared
// max-planck (25,445 surfels, J = 6) at 190 bytes took the area warp on J, lost with it on J + 1
// and kept level 5 refined; J + 1 on the map as it is scores lower than both.
TEST(Codec, OptimizingOneMeasureCodesJPlusOneOnBothMaps) {
  const std::optional<SurfelSet> head = sharedModel("max-planck/maxplanck.ply");
  if (!head) GTEST_SKIP() << "no shared data at " << SURFELWAVE_SHARED_DATA;
  CompressOptions options;
  options.bytes = 190;
  options.optimize = Optimize::kErms;
  Result<SphereMap> map = mapToSphere(*head, options.mapping);
  ASSERT_TRUE(map.ok()) << map.status().toString();
  options.sphere = map->sphere;
  CompressReport report;
  Result<std::vector<uint8_t>> automatic = compress(*head, options, &report);
  ASSERT_TRUE(automatic.ok()) << automatic.status().toString();
  EXPECT_EQ(report.level, 7);
  EXPECT_FALSE(report.area_warp_used);
  const double automatic_key = searchScore(*head, decoded(*automatic).surfels, options.optimize) + kLevelSearchStep * 7;
  options.level_offset = 1;
  CompressReport warped_report;
  Result<std::vector<uint8_t>> warped = compress(*head, options, &warped_report);
  ASSERT_TRUE(warped.ok());
  EXPECT_TRUE(warped_report.area_warp_used);
  EXPECT_LT(automatic_key, searchScore(*head, decoded(*warped).surfels, options.optimize) + kLevelSearchStep * 7);
  options.level_offset = -1;  // the old search's choice, level 5 refined on the map as it is
  options.area_warp = 0.0;
  Result<std::vector<uint8_t>> coarser = compress(*head, options);
  ASSERT_TRUE(coarser.ok());
  DecompressOptions refined;
  refined.level = 6;
  Result<DecodedSurface> coarser_refined = decompress(coarser->data(), coarser->size(), refined);
  ASSERT_TRUE(coarser_refined.ok());
  EXPECT_LT(automatic_key, searchScore(*head, coarser_refined->surfels, options.optimize) + kLevelSearchStep * 5);
}

// 2000 surfels: J = 4 and J + 1 (10242 vertices) is within 8 per surfel. J + 1 is tried only when
// J beat J − 1 and J − 2; the file is the best of the levels tried. (On this smooth blob J beats
// the coarser levels at both rates, so the branch where a coarser grid wins is not exercised here.)
TEST(Codec, TheFinerLevelIsTriedOnlyWhenTheBaseBeatsTheCoarser) {
  Result<Mesh> mesh = generateMesh("blob", 64);
  ASSERT_TRUE(mesh.ok());
  Result<SurfelSet> input = surfelize(*mesh, {.count = 2000, .seed = 5});
  ASSERT_TRUE(input.ok());
  for (std::size_t bytes : {250, 2500}) {
    CompressOptions options;
    options.bytes = bytes;
    options.color = false;
    options.area_warp = 0.0;
    CompressReport report;
    Result<std::vector<uint8_t>> automatic = compress(*input, options, &report);
    ASSERT_TRUE(automatic.ok()) << automatic.status().toString();
    double key[4];  // offsets −2 … 1
    for (int offset : {-2, -1, 0, 1}) {
      options.level_offset = offset;
      CompressReport fixed_report;
      Result<std::vector<uint8_t>> fixed = compress(*input, options, &fixed_report);
      ASSERT_TRUE(fixed.ok());
      key[offset + 2] = levelKey(*input, *fixed, fixed_report.level);
    }
    const bool base_won = key[2] < std::min(key[0], key[1]);
    EXPECT_EQ(report.level_trials, base_won ? 4 : 3) << bytes;
    const double best = base_won ? std::min(key[2], key[3]) : std::min(key[0], key[1]);
    EXPECT_NEAR(levelKey(*input, *automatic, report.level), best, kKeyRounding) << bytes;
  }
}

// With max_error the level is J. This target once hung the search: it narrowed to sizes 136 and
// 138, whose rounded-down geometric mean is 136 again.
TEST(Codec, MaxErrorSearchEndsOnAdjacentSizesAndKeepsTheBaseLevel) {
  CompressOptions search;
  search.color = false;
  search.max_error = 0.01;
  CompressReport searched;
  Result<std::vector<uint8_t>> file = compress(blob(), search, &searched);
  ASSERT_TRUE(file.ok()) << file.status().toString();
  EXPECT_TRUE(searched.max_error_met);
  EXPECT_LE(searched.e_rms, 0.01);
  EXPECT_LT(searched.rate_search_steps, 20);
  EXPECT_EQ(searched.level, 5);
  EXPECT_EQ(searched.level_trials, 0);
}

TEST(Codec, MaxErrorFindsASmallFileThatMeetsIt) {
  // The target: twice the error at full precision.
  Result<MlsError> floor = mlsError(blob(), decoded(compressed(0)).surfels);
  ASSERT_TRUE(floor.ok());
  const double target = 2.0 * floor->e_rms;
  CompressOptions options;
  options.max_error = target;
  CompressReport report;
  Result<std::vector<uint8_t>> file = compress(blob(), options, &report);
  ASSERT_TRUE(file.ok()) << file.status().toString();
  ASSERT_TRUE(report.max_error_met) << report.e_rms << " for " << target;
  EXPECT_LE(report.e_rms, target);
  EXPECT_LT(file->size(), compressed(0).size() / 2);
  EXPECT_GT(report.rate_search_steps, 3);
  // The reported error is that of the returned file.
  Result<MlsError> e = mlsError(blob(), decoded(*file).surfels);
  ASSERT_TRUE(e.ok());
  EXPECT_DOUBLE_EQ(e->e_rms, report.e_rms);
  // About 2 % fewer bytes miss the target (the search stops at 1 % steps; E_RMS is not
  // strictly monotone in the size, so allow one near miss).
  CompressOptions smaller_options;
  smaller_options.bytes = file->size() * 97 / 100;
  smaller_options.level_offset = 0;
  Result<std::vector<uint8_t>> smaller = compress(blob(), smaller_options);
  ASSERT_TRUE(smaller.ok());
  Result<MlsError> worse = mlsError(blob(), decoded(*smaller).surfels);
  EXPECT_GT(worse->e_rms, 0.9 * report.e_rms);
  // An unreachable target returns the full-precision file, flagged.
  CompressReport missed;
  options.max_error = 1e-9;
  ASSERT_TRUE(compress(blob(), options, &missed).ok());
  EXPECT_FALSE(missed.max_error_met);
  EXPECT_GT(missed.e_rms, 1e-9);
}

// The blob compressed with `options` in local frames, in x, y, z and with the automatic choice.
struct EachFrames {
  std::vector<uint8_t> local, xyz, chosen;
  CompressReport report;  // of the automatic choice
};
EachFrames compressedEachWay(CompressOptions options) {
  EachFrames files;
  const std::pair<DetailFrames, std::vector<uint8_t>*> ways[] = {
      {DetailFrames::kLocal, &files.local}, {DetailFrames::kXyz, &files.xyz}, {DetailFrames::kAuto, &files.chosen}};
  for (const auto& [frames, file] : ways) {
    options.frames = frames;
    Result<std::vector<uint8_t>> out = compress(blob(), options, frames == DetailFrames::kAuto ? &files.report : nullptr);
    EXPECT_TRUE(out.ok()) << out.status().toString();
    if (out.ok()) *file = std::move(*out);
  }
  return files;
}

TEST(Codec, LocalFramesBeatXyzDetailsAndAreFlagged) {
  // The blob's error at three rates, with and without local frames. (From 4000 bytes on, the two
  // are within 0.5 %: both code the grid to the resampling's own error.)
  for (std::size_t bytes : {600, 1500, 3000}) {
    CompressOptions options;
    options.bytes = bytes;
    options.color = false;
    const EachFrames files = compressedEachWay(options);
    ASSERT_FALSE(files.local.empty() || files.xyz.empty() || files.chosen.empty());
    EXPECT_EQ(headerFlags(files.local) & 2, 2);
    EXPECT_EQ(headerFlags(files.xyz) & 2, 0);
    const double local_error = symmetricError(blob(), decoded(files.local).surfels);
    EXPECT_LT(local_error, symmetricError(blob(), decoded(files.xyz).surfels)) << bytes;
    // The automatic choice is one of the two, here the local frames.
    EXPECT_TRUE(files.report.local_frames);
    EXPECT_EQ(files.chosen, files.local);
  }
}

// The frames choice's score: log D2 MSE of the file plus that of its quarter prefix, each on the
// decoded surface's own normals.
double framesScore(const std::vector<uint8_t>& file) {
  double score = 0.0;
  for (std::size_t bytes : {file.size(), file.size() / 4}) {
    Result<PointMetrics> m = pointMetrics(blob(), decoded(file, bytes).surfels, {.d2_normals = D2Normals::kOwn});
    EXPECT_TRUE(m.ok());
    score += std::log(std::max(m->ref_to_test.d2_mse, m->test_to_ref.d2_mse));
  }
  return score;
}

TEST(Codec, TheAutomaticFramesAreTheOnesWhoseFileAndQuarterPrefixScoreLower) {
  // On the radial map the local frames win; where the map crushes a cap, on the finer grid, the
  // x, y, z details win at the highest rate. Both choices occur below, and each is the lower
  // score's.
  int local_chosen = 0, xyz_chosen = 0;
  for (bool crushed : {false, true}) {
    for (std::size_t bytes : crushed ? std::vector<std::size_t>{1500, 4000, 12000} : std::vector<std::size_t>{600, 1500, 4000}) {
      CompressOptions options;
      options.bytes = bytes;
      options.color = false;
      options.level_offset = crushed ? 1 : 0;
      options.area_warp = 0.0;
      options.drop_outliers = false;  // the frames are chosen on the file without the mask
      if (crushed) options.sphere = crushedCapMap(blob());
      const EachFrames files = compressedEachWay(options);
      ASSERT_FALSE(files.local.empty() || files.xyz.empty() || files.chosen.empty());
      const bool local_lower = framesScore(files.local) < framesScore(files.xyz);
      EXPECT_EQ(files.report.local_frames, local_lower) << crushed << " " << bytes;
      EXPECT_EQ(files.chosen, local_lower ? files.local : files.xyz) << crushed << " " << bytes;
      ++(local_lower ? local_chosen : xyz_chosen);
    }
  }
  EXPECT_GT(local_chosen, 0);
  EXPECT_GT(xyz_chosen, 0);
}

TEST(Codec, RefusesTooSmallABudgetAndTooFewSurfels) {
  // 80 bytes: the 75-byte header with split colour and the streams' first bytes need more. 90:
  // those fit, but the level search's geometry trial gets too small a share. Either error names
  // the user's budget, not the trial's.
  for (std::size_t bytes : {80, 90}) {
    CompressOptions options;
    options.bytes = bytes;
    Result<std::vector<uint8_t>> file = compress(blob(), options);
    ASSERT_FALSE(file.ok()) << bytes;
    EXPECT_EQ(file.status().code(), ErrorCode::kInvalidArgument);
    const std::string& message = file.status().message();
    EXPECT_NE(message.find("a budget of " + std::to_string(bytes) + " bytes"), std::string::npos) << message;
    EXPECT_NE(message.find(bytes == 80 ? "does not hold the 75-byte header" : "the geometry's share"), std::string::npos)
        << message;
    EXPECT_NE(message.find("--no-color"), std::string::npos) << message;
    options.color = false;  // as the message advises
    Result<std::vector<uint8_t>> geometry = compress(blob(), options);
    ASSERT_TRUE(geometry.ok()) << geometry.status().message();
    EXPECT_LE(geometry->size(), bytes);
  }
  CompressOptions tiny;
  tiny.bytes = 40;
  tiny.color = false;
  const Status too_small = compress(blob(), tiny).status();
  EXPECT_EQ(too_small.code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(too_small.message().find("a budget of 40 bytes does not hold the 46-byte header"), std::string::npos)
      << too_small.message();
  SurfelSet few;
  few.position.resize(5, Eigen::Vector3d::Zero());
  EXPECT_EQ(compress(few).status().code(), ErrorCode::kInvalidArgument);
}

}  // namespace
}  // namespace surfelwave
