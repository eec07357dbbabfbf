// The codec in stage order (Darom et al. 2006, §4; docs/FORMAT.md for the bytes). Departures from
// the paper: the map is made fold-free before resampling (ALGORITHMS.md §10.3), the coefficients
// are weighted by their basis norms so that one threshold sequence allocates bits across levels
// and channels (§2.6, §10.2), and the stream is embedded and cut at an exact byte budget.
#include "surfelwave/codec.h"

#include <Eigen/LU>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <optional>

#include "coding/container.h"
#include "coding/stream_interleave.h"
#include "coding/trim_mask.h"
#include "coding/zerotree.h"
#include "sphere/area_warp.h"
#include "sphere/cell_fit.h"
#include "sphere/color_transfer.h"
#include "sphere/icosphere.h"
#include "sphere/resample.h"
#include "surfelwave/metrics.h"
#include "surfelwave/prep.h"
#include "transform/klt.h"
#include "transform/local_frame.h"
#include "transform/spherical_wavelet.h"
#include "util/knn.h"
#include "util/little_endian.h"
#include "util/stage_clock.h"

namespace surfelwave {
namespace {

// Resampling: a node enters a grid vertex's value only when it lies within this many local
// spacings of the vertex's nearest node in 3-D (ResampleOptions::geometry_gate).
constexpr double kGeometryGate = 4.0;

// A grid vertex this many times farther than "far" (below) from every surfel is grossly far.
constexpr double kGrossFactor = 4.0;

// The snap mask's reach off the tangent plane, in nearest-surfel radii (CompressOptions::
// snap_plane_factor): the default, and the coarser one the automatic split also tries.
constexpr double kSnapPlaneFactor = 0.5;
constexpr double kCoarseSnapPlaneFactor = 2.0;

// A map folded on more surfels than this is refused (kNotGenusZero) unless allow_folds.
constexpr double kMaxFoldedFraction = 0.01;

int gridLevelFor(std::size_t surfels, int offset) {
  int j = 0;
  while (j < kMaxLevel && Icosphere::vertexCount(j) <= surfels) ++j;
  return std::clamp(j + offset, 1, kMaxLevel);
}

// The header bytes of a file of `surfels` input surfels with geometry, colour (joint unless split)
// or both in streams of their own.
std::size_t headerBytes(std::size_t surfels, bool color, bool split) {
  ContainerHeader h;
  h.surfel_count = uint32_t(surfels);
  h.layout = uint8_t(kLayoutGeometry | (color ? kLayoutColor : 0));
  h.flags = split ? kFlagSplitColor : 0;
  return containerHeaderSize(h);
}

// The error of a budget of `limit` bytes that does not hold a header of `header_bytes` and the
// streams' first bytes.
std::string budgetTooSmall(std::size_t limit, std::size_t header_bytes, bool split) {
  return "compress: a budget of " + std::to_string(limit) + " bytes does not hold the " + std::to_string(header_bytes) +
         "-byte header and the streams' first bytes" +
         (split ? " (colour in a stream of its own; --no-color codes the geometry alone in fewer)" : "");
}

// The KLT as the file stores it: the basis rounded to multiples of 2^-14, the mean to float. The
// encoder applies exactly the stored matrix, the decoder its inverse.
// In a version-2.0 file (a basis of three channels) the basis is instead the rotation of its
// quantised quaternion, a reflection made a rotation first by turning its last column round.
void quantiseKlt(const Klt& klt, ContainerHeader& header) {
  const Eigen::Index c = klt.basis.rows();
  header.klt_mean.resize(std::size_t(c));
  header.klt_basis.resize(std::size_t(c * c));
  for (Eigen::Index r = 0; r < c; ++r) header.klt_mean[std::size_t(r)] = float(klt.mean[r]);
  if (c == 3) {
    Eigen::Matrix3d rotation = klt.basis;
    if (rotation.determinant() < 0.0) rotation.col(2) = -rotation.col(2);
    header.geometry_rotation = quantiseRotation(rotation);
    const std::array<int16_t, 9> basis = rotationBasis(header.geometry_rotation);
    header.klt_basis.assign(basis.begin(), basis.end());
    return;
  }
  for (Eigen::Index r = 0; r < c; ++r)
    for (Eigen::Index k = 0; k < c; ++k)
      header.klt_basis[std::size_t(r * c + k)] =
          int16_t(std::clamp(std::lround(klt.basis(r, k) * 16384.0), -32767L, 32767L));
}

// A new vertex of a refinement whose edge is longer than this many times the median edge of its
// level spans a gap (decompress without a snap mask).
constexpr double kGapFactor = 2.0;

// The lengths (columns 0–2) of the level-j edges that `stencils` subdivide, in stencil order, and
// kGapFactor × their median: a longer edge spans a part the map crushed or a hole, and its
// butterfly midpoint lies off the surface. Infinite on a degenerate grid (no edge is a gap).
// `sorted` is scratch.
double gapLength(std::span<const OddVertexStencil> stencils, const Eigen::MatrixXd& signal, std::vector<double>& length,
                 std::vector<double>& sorted) {
  length.resize(stencils.size());
  for (std::size_t k = 0; k < stencils.size(); ++k)
    length[k] = (signal.block<1, 3>(stencils[k].v0, 0) - signal.block<1, 3>(stencils[k].v1, 0)).norm();
  sorted = length;
  std::nth_element(sorted.begin(), sorted.begin() + std::ptrdiff_t(sorted.size() / 2), sorted.end());
  const double median = sorted[sorted.size() / 2];
  return median > 0.0 ? kGapFactor * median : std::numeric_limits<double>::infinity();
}

// Interpolating butterfly subdivision from level `from` to the sphere's level (the predict step of
// the inverse transform with zero details and no update, so the coded vertices keep their values).
// A new vertex flagged in `snapped` (indexed by vertex, any length) takes the value of its edge's
// end v0 instead: the encoder flags those the butterfly would put far off the surface.
// With `gaps` (a departure from plain subdivision, for a decoder without a snap mask): a new
// vertex whose edge is longer than gapLength also takes v0's value and is flagged in *gaps
// (resized to the sphere's vertex count, flags below V_from kept).
void butterflyRefine(const Icosphere& sphere, int from, Eigen::MatrixXd& signal, const std::vector<uint8_t>& snapped = {},
                     std::vector<uint8_t>* gaps = nullptr) {
  if (gaps) gaps->resize(Icosphere::vertexCount(sphere.level()), 0);
  std::vector<double> length, sorted;
  for (int j = from; j < sphere.level(); ++j) {
    const std::span<const OddVertexStencil> stencils = sphere.stencils(j);
    const Eigen::Index first = Eigen::Index(Icosphere::vertexCount(j));
    const double longest = gaps ? gapLength(stencils, signal, length, sorted) : std::numeric_limits<double>::infinity();
#pragma omp parallel for schedule(static)
    for (std::ptrdiff_t k = 0; k < std::ptrdiff_t(stencils.size()); ++k) {
      const OddVertexStencil& s = stencils[std::size_t(k)];
      const std::size_t v = std::size_t(first + k);
      const bool gap = gaps && length[std::size_t(k)] > longest;
      if (gap) (*gaps)[v] = 1;
      if ((v < snapped.size() && snapped[v]) || gap)
        signal.row(first + k) = signal.row(s.v0);
      else
        signal.row(first + k) = 0.5 * (signal.row(s.v0) + signal.row(s.v1)) + 0.125 * (signal.row(s.f0) + signal.row(s.f1)) -
                                0.0625 * (signal.row(s.w[0]) + signal.row(s.w[1]) + signal.row(s.w[2]) + signal.row(s.w[3]));
    }
  }
}

// The same rule inside the coded levels (a departure from the paper's decoder): a vertex of
// band j < `to` whose geometry details were not received (`uncoded`) sits at the butterfly's
// prediction, which on an edge longer than gapLength lies off the surface as in a refinement.
// Such vertices are flagged in the result (V_to entries) in a band where most of the long edges'
// vertices are uncoded, so that the coder has not reached their details yet; where most are coded,
// the few left have small details (the bunny's 4 bpp file: 4.5 % uncoded on the finest band) and
// are the only points of a thin part. A low-rate file or a short prefix of a fine level leaves
// them where the map crushed a part or spans a hole (the bunny at 2,177 bytes on level 6, 73 %
// uncoded on the finest band: D2 45.0 dB with them, 46.3 without).
std::vector<uint8_t> uncodedGaps(const Icosphere& sphere, int to, const std::vector<uint8_t>& uncoded,
                                 const Eigen::MatrixXd& signal) {
  std::vector<uint8_t> gaps(Icosphere::vertexCount(to), 0);
  std::vector<double> length, sorted;
  std::vector<std::size_t> long_uncoded;
  for (int j = 0; j < to; ++j) {
    const std::span<const OddVertexStencil> stencils = sphere.stencils(j);
    const std::size_t first = Icosphere::vertexCount(j);
    const double longest = gapLength(stencils, signal, length, sorted);
    std::size_t long_edges = 0;
    long_uncoded.clear();
    for (std::size_t k = 0; k < stencils.size(); ++k) {
      if (length[k] <= longest) continue;
      ++long_edges;
      if (uncoded[first + k]) long_uncoded.push_back(first + k);
    }
    if (2 * long_uncoded.size() > long_edges)
      for (std::size_t v : long_uncoded) gaps[v] = 1;
  }
  return gaps;
}

// far[v]: grid vertex v (at its resampled position) lies farther than factor × the nearest
// surfel's radius from every surfel or farther than plane_factor × that radius from its tangent
// plane (1), or farther than kGrossFactor × factor × that radius from every surfel (2).
std::vector<uint8_t> farFromSurfels(const SurfelSet& surfels, const PointKdTree& tree,
                                    const std::vector<Eigen::Vector3d>& grid_positions, double factor,
                                    double plane_factor = std::numeric_limits<double>::infinity()) {
  std::vector<uint8_t> far(grid_positions.size());
#pragma omp parallel for schedule(static)
  for (std::size_t v = 0; v < grid_positions.size(); ++v) {
    uint32_t nearest = 0;
    double d2 = 0.0;
    tree.knn(grid_positions[v], 1, &nearest, &d2);
    const double radius = surfels.radius[nearest], reach = factor * radius;
    const double off_plane = std::abs(surfels.normal[nearest].dot(grid_positions[v] - surfels.position[nearest]));
    far[v] = d2 > kGrossFactor * kGrossFactor * reach * reach ? 2 : d2 > reach * reach || off_plane > plane_factor * radius ? 1 : 0;
  }
  return far;
}

// The outlier mask's choice: of the candidate decoded points, the ones whose removal lowers D2,
// the larger of its two mean squared plane distances (along the nearest input surfel's normal).
// Removing a point takes its own term from the decoded-to-input mean and, for each input surfel
// it is the nearest decoded point to, adds that surfel's step to its next-nearest decoded point to
// the input-to-decoded mean. The candidates go in order of the sum of the two, and the prefix
// with the lowest larger mean is chosen (empty if none is below the unmasked one).
std::vector<uint32_t> outliersByGain(const SurfelSet& surfels, const PointKdTree& surfel_tree,
                                     const std::vector<Eigen::Vector3d>& decoded, const std::vector<uint8_t>& candidate) {
  const PointKdTree decoded_tree(decoded);
  std::vector<double> own(decoded.size(), 0.0);  // the point's squared plane distance
#pragma omp parallel for schedule(static)
  for (std::size_t k = 0; k < decoded.size(); ++k) {
    uint32_t nearest = 0;
    double d2 = 0.0;
    surfel_tree.knn(decoded[k], 1, &nearest, &d2);
    const double plane = surfels.normal[nearest].dot(decoded[k] - surfels.position[nearest]);
    own[k] = plane * plane;
  }
  std::vector<uint32_t> nearest(surfels.size(), UINT32_MAX);
  std::vector<double> term(surfels.size(), 0.0), step(surfels.size(), 0.0);
#pragma omp parallel for schedule(static)
  for (std::size_t i = 0; i < surfels.size(); ++i) {
    uint32_t index[2];
    double d2[2];
    const std::size_t found = decoded_tree.knn(surfels.position[i], 2, index, d2);
    const double first = surfels.normal[i].dot(surfels.position[i] - decoded[index[0]]);
    term[i] = first * first;
    if (found < 2 || !candidate[index[0]]) continue;
    const double second = surfels.normal[i].dot(surfels.position[i] - decoded[index[1]]);
    nearest[i] = index[0];
    step[i] = second * second - first * first;
  }
  double to_input = 0.0, to_decoded = 0.0;  // the two sums
  for (double e : own) to_input += e;
  for (double e : term) to_decoded += e;
  std::vector<double> added(decoded.size(), 0.0);  // to the input-to-decoded sum, by removal
  for (std::size_t i = 0; i < surfels.size(); ++i)
    if (nearest[i] != UINT32_MAX) added[nearest[i]] += step[i];
  const double n_decoded = double(decoded.size()), n_input = double(surfels.size());
  std::vector<uint32_t> order;
  for (std::size_t k = 0; k < decoded.size(); ++k)
    if (candidate[k]) order.push_back(uint32_t(k));
  auto gain = [&](uint32_t k) { return own[k] / n_decoded - added[k] / n_input; };
  std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return gain(a) > gain(b); });
  double best = std::max(to_input / n_decoded, to_decoded / n_input);
  std::size_t best_count = 0;
  for (std::size_t count = 1; count <= order.size() && count < decoded.size(); ++count) {
    to_input -= own[order[count - 1]];
    to_decoded += added[order[count - 1]];
    const double d2 = std::max(to_input / (n_decoded - double(count)), to_decoded / n_input);
    if (d2 < best) {
      best = d2;
      best_count = count;
    }
  }
  order.resize(best_count);
  return order;
}

// The trim flags of the mask-level vertices: a region is trimmed when most of its vertices are
// far, or when any is grossly far (one such vertex left in costs more than a region's coverage).
std::vector<uint8_t> trimFlags(const std::vector<uint8_t>& far, const Icosphere& grid, int mask_level) {
  const std::vector<int32_t> owner = trimRegionOwners(grid, mask_level);
  const std::size_t regions = Icosphere::vertexCount(mask_level);
  std::vector<uint32_t> far_count(regions, 0), size(regions, 0);
  std::vector<uint8_t> gross(regions, 0);
  for (std::size_t v = 0; v < far.size(); ++v) {
    const auto t = std::size_t(owner[v]);
    far_count[t] += far[v] > 0;
    gross[t] |= far[v] == 2;
    ++size[t];
  }
  std::vector<uint8_t> trimmed(regions);
  for (std::size_t t = 0; t < regions; ++t) trimmed[t] = gross[t] || 2 * far_count[t] > size[t];
  return trimmed;
}

// The fraction of grid triangles whose pulled-back triangle (at the resampled positions) faces
// against the nearest surfel's normal, counted against the majority orientation.
double flippedTriangleFraction(const SurfelSet& surfels, const PointKdTree& tree,
                               const std::vector<Eigen::Vector3d>& positions,
                               const std::vector<std::array<int32_t, 3>>& triangles) {
  std::size_t along = 0, against = 0;
#pragma omp parallel for schedule(static) reduction(+ : along, against)
  for (std::size_t t = 0; t < triangles.size(); ++t) {
    const Eigen::Vector3d& a = positions[std::size_t(triangles[t][0])];
    const Eigen::Vector3d& b = positions[std::size_t(triangles[t][1])];
    const Eigen::Vector3d& c = positions[std::size_t(triangles[t][2])];
    const Eigen::Vector3d normal = (b - a).cross(c - a);
    if (!(normal.squaredNorm() > 0.0)) continue;
    uint32_t nearest = 0;
    double d2 = 0.0;
    tree.knn((a + b + c) / 3.0, 1, &nearest, &d2);
    if (normal.dot(surfels.normal[nearest]) >= 0.0)
      ++along;
    else
      ++against;
  }
  return along + against == 0 ? 0.0 : double(std::min(along, against)) / double(along + against);
}

// kept[v] for the vertices of `grid` from the mask-level flags.
std::vector<uint8_t> keptVertices(const Icosphere& grid, int mask_level, const std::vector<uint8_t>& trimmed) {
  const std::size_t n = grid.vertices().size();
  std::vector<uint8_t> kept(n);
  if (grid.level() <= mask_level) {
    for (std::size_t v = 0; v < n; ++v) kept[v] = !trimmed[v];
    return kept;
  }
  const std::vector<int32_t> owner = trimRegionOwners(grid, mask_level);
  for (std::size_t v = 0; v < n; ++v) kept[v] = !trimmed[std::size_t(owner[v])];
  return kept;
}

// Radii at most kRadiusCap × their median: a grid triangle stretched across a badly mapped part
// would otherwise give splats the size of the model.
constexpr double kRadiusCap = 4.0;
void capRadii(std::vector<double>& radius) {
  if (radius.empty()) return;
  std::vector<double> sorted = radius;
  std::nth_element(sorted.begin(), sorted.begin() + std::ptrdiff_t(sorted.size() / 2), sorted.end());
  const double cap = kRadiusCap * sorted[sorted.size() / 2];
  for (double& r : radius) r = std::min(r, cap);
}

// Drops the vertices with kept[v] = 0 from the surfels and the mesh (with the triangles that
// touch them); returns how many went.
std::size_t keepVertices(const std::vector<uint8_t>& kept, SurfelSet& surfels, Mesh& mesh) {
  std::vector<uint32_t> index(kept.size(), UINT32_MAX);
  uint32_t count = 0;
  for (std::size_t v = 0; v < kept.size(); ++v)
    if (kept[v]) index[v] = count++;
  auto compact = [&](auto& values) {
    if (values.empty()) return;
    for (std::size_t v = 0; v < kept.size(); ++v)
      if (kept[v]) values[index[v]] = values[v];
    values.resize(count);
  };
  for (SurfelSet* set : {&surfels, &mesh.vertices}) {
    compact(set->position);
    compact(set->normal);
    compact(set->color);
    compact(set->radius);
  }
  std::vector<std::array<uint32_t, 3>> triangles;
  triangles.reserve(mesh.triangles.size());
  for (const auto& t : mesh.triangles)
    if (kept[t[0]] && kept[t[1]] && kept[t[2]]) triangles.push_back({index[t[0]], index[t[1]], index[t[2]]});
  mesh.triangles = std::move(triangles);
  return kept.size() - count;
}

// The KLT of local-frame mode: x, y, z keep their axes (the frames rotate them per vertex) and
// only the colour channels are decorrelated.
Klt kltWithGeometryInPlace(const Eigen::MatrixXd& signal, const std::vector<double>& weights) {
  Klt klt = fitKlt(signal, weights);
  klt.basis.setIdentity();
  const Eigen::Index c = signal.cols();
  if (c > 3) {
    const Klt colour = fitKlt(signal.rightCols(c - 3), weights);
    klt.basis.bottomRightCorner(c - 3, c - 3) = colour.basis;
  }
  return klt;
}

// D2 MSE, symmetric: the larger direction.
double symmetricD2(const PointMetrics& m) { return std::max(m.ref_to_test.d2_mse, m.test_to_ref.d2_mse); }

// A decode whose normals and radii no measure reads (D2 on the input's normals, Y, the outlier
// candidates): the grid mesh's, without fitting them to the decoded points.
const DecompressOptions kPositionsOnly = [] {
  DecompressOptions o;
  o.mesh_splats = true;
  return o;
}();

// The symmetric point-to-plane MSE between the input and the surface a file decodes to with
// `decode`, with `normals` as pointMetrics takes them. On the decoded surface's own normals
// (kOwn) it is what the frames choice compares.
Result<double> surfaceError(const PointMetricsReference& input, const std::vector<uint8_t>& file, D2Normals normals,
                            DecompressOptions decode = {}) {
  decode.mesh_splats = normals == D2Normals::kTransferred;  // the decoded normals are not used
  Result<DecodedSurface> decoded = decompress(file.data(), file.size(), decode);
  if (!decoded.ok()) return decoded.status();
  Result<PointMetrics> m = input.against(decoded->surfels, normals);
  if (!m.ok()) return m.status();
  return symmetricD2(*m);
}

// Row weights of the coded coefficients: the basis norms (§2.6), and in local-frame mode the
// tangential weights on columns 1 and 2 of the wavelet bands.
void weightCoefficients(const SphericalWavelet& wavelet, bool local_frames, bool forward, Eigen::MatrixXd& c) {
  const std::vector<double>& norms = wavelet.basisNorms();
  for (Eigen::Index i = 0; i < c.rows(); ++i) {
    if (forward)
      c.row(i) *= norms[std::size_t(i)];
    else
      c.row(i) /= norms[std::size_t(i)];
  }
  if (!local_frames) return;
  for (int j = 0; j < wavelet.level(); ++j) {
    const auto first = Eigen::Index(Icosphere::vertexCount(j)), last = Eigen::Index(Icosphere::vertexCount(j + 1));
    const double w = tangentialWeight(j, wavelet.level());
    auto tangential = c.block(first, 1, last - first, 2);
    if (forward)
      tangential *= w;
    else if (w > 0.0)
      tangential /= w;
    else
      tangential.setZero();
  }
}

// The decoder's synthesis of decoded coefficients of a level-`coded_level` grid: unweighting, local
// frames, the inverse wavelet transform, to the signal at `level` (butterfly subdivision above the
// coded level). Below it, the coded level's signal at that level's vertices (the grids are nested)
// rather than the partial synthesis, whose coarse signal the lifting's update step has smoothed:
// where a crushed map leaves large details, it lies far off the surface (the bunny's 4 bpp file
// on level 6, decoded on level 5: D2 45.84 dB partially synthesised, 64.86 so).
// With `gaps` (columns 0–2 a rotation of x, y, z), the gap vertices of uncodedGaps and of
// butterflyRefine are flagged there (V_level entries).
Eigen::MatrixXd synthesise(Eigen::MatrixXd coded, int coded_level, int level, bool local_frames,
                           const std::vector<uint8_t>& snapped = {}, std::vector<uint8_t>* gaps = nullptr) {
  const std::shared_ptr<const SphericalWavelet> wavelet = SphericalWavelet::get(coded_level);
  std::vector<uint8_t> uncoded;
  if (gaps) {
    uncoded.resize(std::size_t(coded.rows()));
    for (Eigen::Index i = 0; i < coded.rows(); ++i) uncoded[std::size_t(i)] = (coded.block<1, 3>(i, 0).array() == 0.0).all();
  }
  weightCoefficients(*wavelet, local_frames, false, coded);
  if (local_frames) geometryFromLocalFrames(*wavelet, coded);
  wavelet->inverse(coded);
  if (gaps) *gaps = uncodedGaps(wavelet->sphere(), std::min(level, coded_level), uncoded, coded);
  if (level <= coded_level) {
    coded.conservativeResize(Eigen::Index(Icosphere::vertexCount(level)), Eigen::NoChange);
    return coded;
  }
  Eigen::MatrixXd signal = Eigen::MatrixXd::Zero(Eigen::Index(Icosphere::vertexCount(level)), coded.cols());
  signal.topRows(coded.rows()) = coded;
  butterflyRefine(*Icosphere::get(level), coded_level, signal, snapped, gaps);
  return signal;
}

// The deferred masks follow the first kDeferral × their size coefficient bytes: a prefix holds
// them only where they are at most a fifth of it, and a shorter one, which would gain less from
// them than they cost, decodes without them.
constexpr std::size_t kDeferral = 4;
// A hole mask at the stream's start holds at most 1/kFrontMaskShare of the budget (encodeOnGrid).
constexpr std::size_t kFrontMaskShare = 256;

// A mask block, at the start of the stream or deferred (FORMAT.md §3.1, §3.5): its size (LEB128),
// its level (bit 7: the neighbour model), its flags; decompress reads it back with readMask.
void appendMaskBlock(const CodedMask& mask, int level, std::vector<uint8_t>& blocks) {
  for (std::size_t rest = mask.bytes.size();; rest >>= 7) {
    blocks.push_back(uint8_t((rest & 0x7F) | (rest > 0x7F ? 0x80 : 0)));
    if (rest <= 0x7F) break;
  }
  blocks.push_back(uint8_t(level | (mask.model == MaskModel::kNeighbours ? 0x80 : 0)));
  blocks.insert(blocks.end(), mask.bytes.begin(), mask.bytes.end());
}

Eigen::RowVectorXd headerMean(const ContainerHeader& header) {
  Eigen::RowVectorXd mean(header.channels());
  for (int k = 0; k < header.channels(); ++k) mean[k] = header.klt_mean[std::size_t(k)];
  return mean;
}

// Colour has a stream of its own: the options ask for colour, the input has it, and not jointly.
bool splitColour(const CompressOptions& options, const SurfelSet& surfels) {
  return options.color && surfels.hasColors() && !options.joint_color;
}

// The byte budget the options ask for (0: none).
std::size_t byteLimit(const CompressOptions& options, std::size_t surfels) {
  if (options.bits_per_surfel > 0.0) return std::size_t(std::floor(options.bits_per_surfel * double(surfels) / 8.0));
  return options.bytes;
}

// What compress prepares once for every grid level it codes on: the input with its attributes
// completed, its bounding box and its map.
struct Prepared {
  SurfelSet work;
  Eigen::Vector3d lo, hi;
  SphereMap map;                          // the map the file is coded on
  std::vector<Eigen::Vector3d> unwarped;  // when map is area-warped: the map before the warp
  std::optional<PointMetricsReference> metrics;  // of `work`, for every D2 the encoder measures
  std::optional<MlsReference> mls;               // of `work`, for the E_RMS of the level search's scores
};

// The level search's score of a decoded surface (lower is better): 2 ln E_RMS + ln D2 MSE, the
// geometric mean of the paper's measure and pc_error's, so that a dB of either counts the same;
// or one of them alone, doubled (Optimize).
Result<double> surfaceScore(Prepared& prepared, const SurfelSet& decoded, Optimize optimize) {
  Result<PointMetrics> m = prepared.metrics->against(decoded);
  if (!m.ok()) return m.status();
  const double d2_term = std::log(std::max(symmetricD2(*m), 1e-300));
  if (optimize == Optimize::kD2) return 2.0 * d2_term;
  if (!prepared.mls) {
    Result<MlsReference> reference = MlsReference::prepare(prepared.work);
    if (!reference.ok()) return reference.status();
    prepared.mls = std::move(*reference);
  }
  Result<MlsError> e = prepared.mls->against(decoded);
  if (!e.ok()) return e.status();
  const double e_term = 2.0 * std::log(std::max(e->e_rms, 1e-150));
  return optimize == Optimize::kErms ? 2.0 * e_term : e_term + d2_term;
}

// The file on the level-`level` grid: every stage from the resampling on. `r` keeps what the
// earlier stages reported. `split_geometry_trial`: the options code the geometry alone as a trial
// of a split-colour file's level search, and its candidates are decoded as that file's geometry.
Result<std::vector<uint8_t>> encodeOnGrid(const Prepared& prepared, int level, const CompressOptions& options,
                                          CompressReport& r, StageClock& clock, bool split_geometry_trial = false) {
  const SurfelSet& work = prepared.work;
  const std::size_t n = work.size();
  const Eigen::Vector3d &lo = prepared.lo, &hi = prepared.hi;
  const SphereMap* map = &prepared.map;
  // `header` describes the channels transformed together: all of them in joint mode, the
  // geometry alone when colour has a stream of its own (its header is made at the end).
  ContainerHeader header;
  header.surfel_count = uint32_t(n);
  header.center = (0.5 * (lo + hi)).cast<float>();
  header.scale = float((hi - lo).norm());
  const bool with_color = options.color && work.hasColors();
  const bool split = splitColour(options, work);
  // Candidates are decoded as the file's decoder puts them out: a split file's geometry (or
  // its trials) keeps the gap vertices.
  DecompressOptions as_put_out;
  as_put_out.keep_gaps = split || split_geometry_trial;
  DecompressOptions positions_only = kPositionsOnly;
  positions_only.keep_gaps = as_put_out.keep_gaps;
  header.layout = uint8_t(kLayoutGeometry | (with_color && !split ? kLayoutColor : 0));
  header.color_weight = float(split ? 1.0 : options.color_weight);
  const int channels = header.channels();
  r.channels = with_color ? 6 : 3;
  r.split_color = split;

  clock.begin("resample", 0.8);
  header.level = uint8_t(level);
  r.level = level;
  const std::shared_ptr<const Icosphere> grid = Icosphere::get(level);
  r.grid_vertices = grid->vertices().size();
  Eigen::MatrixXd values(Eigen::Index(n), channels);
  const Eigen::Vector3d center = header.center.cast<double>();
  const double inv_scale = 1.0 / double(header.scale);
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Index row = Eigen::Index(i);
    values.block<1, 3>(row, 0) = ((work.position[i] - center) * inv_scale).transpose();
    if (channels > 3) values.block<1, 3>(row, 3) = (work.color[i].cast<double>() * double(header.color_weight)).transpose();
  }
  ResampleReport resample_report;
  ResampleOptions resample_options;
  resample_options.geometry_gate = kGeometryGate;
  Result<Eigen::MatrixXd> signal = resampleOnSphere(map->sphere, values, grid->vertices(), resample_options, &resample_report);
  if (!signal.ok()) return signal.status();
  r.resample_fallback = resample_report.fallback_targets;
  const std::size_t limit = byteLimit(options, n);
  std::vector<Eigen::Vector3d> grid_positions(grid->vertices().size());
  for (std::size_t v = 0; v < grid_positions.size(); ++v)
    grid_positions[v] = center + double(header.scale) * signal->block<1, 3>(Eigen::Index(v), 0).transpose();
  // Split colour lives on a grid color_level_offset levels finer (the decoder subdivides the
  // geometry to it), never coarser than the first level with more vertices than surfels: the
  // level search weighs the geometry alone, and a grid with fewer vertices than surfels drops
  // colour detail.
  const int color_level =
      split ? std::min(std::max(level + std::clamp(options.color_level_offset.value_or(0), 0, 2), gridLevelFor(n, 0)), kMaxLevel) : level;
  // The cell fit where the decoder outputs this grid: refined by the butterfly, vertices fitted to
  // their cells' planes give a surface on the inner side of a convex part (the blob coded on level
  // 3 under level-5 colour: D2 −3.9 dB).
  r.cell_fit_vertices = 0;
  r.cell_fit_shift_dbb = 0.0;
  if (options.fit_cells && color_level == level) {
    CellFitReport fit;
    fitVerticesToCells(work.position, work.normal, grid_positions, &fit);
    for (std::size_t v = 0; v < grid_positions.size(); ++v)
      signal->block<1, 3>(Eigen::Index(v), 0) = ((grid_positions[v] - center) * inv_scale).transpose();
    r.cell_fit_vertices = fit.moved;
    r.cell_fit_shift_dbb = fit.rms_shift * inv_scale;
  }
  const PointKdTree surfel_tree(work.position);
  const bool refused = options.sphere.empty() && r.mapping.folded_fraction > kMaxFoldedFraction && !options.allow_folds;
  if (options.measure_map_quality || refused)
    r.flipped_grid_fraction = flippedTriangleFraction(work, surfel_tree, grid_positions, grid->triangles(level));
  if (refused) {
    char evidence[160];
    std::snprintf(evidence, sizeof evidence, "%.1f %% of the surfels and %.1f %% of the grid triangles",
                  100.0 * r.mapping.folded_fraction, 100.0 * r.flipped_grid_fraction);
    const SurfelTopology& topology = r.mapping.topology;
    const std::string cause =
        !topology.trusted()                  ? ""
        : topology.largest_piece.genus > 0 ? "; a handle or a tunnel has no fold-free map onto the sphere"
                                             : "; the surface is genus 0, so it is probably sampled too sparsely for the "
                                               "surfel graph to follow it, or its normals are wrong";
    return Status(ErrorCode::kNotGenusZero,
                  std::string("compress: the spherical map stays folded on ") + evidence +
                      " (pulled back onto the surface), where a genus-0 surface maps without folds. The surfels have " +
                      describeSurfelTopology(topology) + cause + ". allow_folds (--allow-folds) codes it anyway, badly");
  }
  r.header_bytes = headerBytes(n, with_color, split);
  const std::size_t coded_header_bytes = headerBytes(n, channels > 3, false);  // of a file of the coded channels alone
  r.trimmed_vertices = r.trim_mask_bytes = r.snapped_vertices = r.snap_mask_bytes = 0;  // a report may be reused
  r.outlier_vertices = r.outlier_mask_bytes = 0;
  // Each mask as its size (LEB128), its level, the mask: the hole mask at the stream's start, the
  // snap and outlier masks deferred behind the first coefficients (FORMAT.md §3.5), so that a
  // prefix too short to gain from them decodes without them.
  std::vector<uint8_t> front_blocks, deferred_blocks;
  auto maskBytes = [&] { return front_blocks.size() + deferred_blocks.size() + (deferred_blocks.empty() ? 0 : 4); };
  std::vector<uint8_t> kept;        // per grid vertex; empty: all kept
  std::vector<uint8_t> trimmed_regions;  // the mask: per vertex of level trim_level
  int trim_level = 0;
  if (options.trim_holes) {
    const std::vector<uint8_t> far = farFromSurfels(work, surfel_tree, grid_positions, options.trim_factor);
    // The finest mask level whose mask costs at most a share of the coefficient budget: J at
    // 1/64, J − 1 at 1/32, J − 2 at 1/16; else none.
    const std::size_t budget = limit > r.header_bytes ? limit - r.header_bytes : 0;
    const int coarsest = level - 2;
    for (const auto& [mask_level, share] : {std::pair{level, 64}, std::pair{level - 1, 32}, std::pair{coarsest, 16}}) {
      if (mask_level < 0 || std::find(far.begin(), far.end(), 1) == far.end()) break;
      const std::vector<uint8_t> trimmed = trimFlags(far, *grid, mask_level);
      if (std::find(trimmed.begin(), trimmed.end(), 1) == trimmed.end()) continue;
      const CodedMask mask = encodeTrimMaskCheaper(trimmed, *grid, mask_level);
      if (limit > 0 && mask.bytes.size() * std::size_t(share) > budget) continue;
      // The mask at the stream's start costs every prefix, so it holds at most 1/256 of the
      // budget (J − 2's share, 1/16, of a prefix a sixteenth of the file). A finer mask than
      // J − 2's, or one that does not fit there, is deferred (version 1.7): behind J − 2's where
      // that one is cheaper and fits, else alone. A prefix too short for it then trims with the
      // coarse mask, or not at all, as a file of its size would, instead of spending its
      // coefficient bytes on a mask sized for the whole file.
      auto fitsUpFront = [&](const CodedMask& m) { return limit == 0 || m.bytes.size() * kFrontMaskShare <= budget; };
      std::vector<uint8_t> coarse_trimmed;
      if (mask_level > coarsest && coarsest >= 0) coarse_trimmed = trimFlags(far, *grid, coarsest);
      const CodedMask coarse_mask = std::find(coarse_trimmed.begin(), coarse_trimmed.end(), 1) != coarse_trimmed.end()
                                        ? encodeTrimMaskCheaper(coarse_trimmed, *grid, coarsest)
                                        : CodedMask{};
      const bool coarse_first =
          !coarse_mask.bytes.empty() && coarse_mask.bytes.size() < mask.bytes.size() && fitsUpFront(coarse_mask);
      if (!coarse_first && fitsUpFront(mask)) {
        appendMaskBlock(mask, mask_level, front_blocks);
      } else {
        if (coarse_first) appendMaskBlock(coarse_mask, coarsest, front_blocks);
        appendMaskBlock(mask, mask_level, deferred_blocks);
        header.flags |= kFlagDeferredTrimMask;
      }
      kept = keptVertices(*grid, mask_level, trimmed);
      trimmed_regions = trimmed;
      trim_level = mask_level;
      r.trimmed_vertices = std::size_t(std::count(kept.begin(), kept.end(), 0));
      break;
    }
  }
  r.trim_mask_bytes = front_blocks.size() + deferred_blocks.size();

  const std::size_t color_vertices = Icosphere::vertexCount(color_level);
  std::vector<uint8_t> color_kept;  // empty: all kept
  if (split && !kept.empty())
    color_kept = color_level == level ? kept : keptVertices(*Icosphere::get(color_level), trim_level, trimmed_regions);
  // The snap mask (a departure from the paper). Where the map crushed a part of the surface, grid
  // edges span it, and the butterfly puts their new vertices far off the surface. Refining the
  // resampled geometry to the colour level, the encoder flags every new vertex farther than
  // trim_factor × the nearest surfel's radius from all surfels or farther than snap_plane_factor
  // × it off that surfel's tangent plane; the decoder gives a flagged vertex the value of its
  // edge's end v0.
  Eigen::MatrixXd refined;  // the resampled geometry refined (and snapped) to the colour level
  if (color_level > level) {
    refined = Eigen::MatrixXd::Zero(Eigen::Index(color_vertices), 3);
    refined.topRows(signal->rows()) = signal->leftCols(3);
    std::vector<uint8_t> snapped(color_vertices, 0);
    for (int j = level; j < color_level; ++j) {
      const std::shared_ptr<const Icosphere> finer = Icosphere::get(j + 1);
      butterflyRefine(*finer, j, refined);
      const std::size_t first = Icosphere::vertexCount(j);
      std::vector<Eigen::Vector3d> positions(Icosphere::vertexCount(j + 1) - first);
      for (std::size_t k = 0; k < positions.size(); ++k)
        positions[k] = center + double(header.scale) * refined.row(Eigen::Index(first + k)).transpose();
      // Off the tangent plane: what D2 measures.
      const std::vector<uint8_t> far = farFromSurfels(work, surfel_tree, positions, options.trim_factor,
                                                      options.snap_plane_factor.value_or(kSnapPlaneFactor));
      const std::span<const OddVertexStencil> stencils = finer->stencils(j);
      for (std::size_t k = 0; k < far.size(); ++k) {
        const OddVertexStencil& s = stencils[k];
        // Next to a hole the stencil reaches trimmed vertices, whose values are far off the
        // surface and, decoded, far from the encoder's: those new vertices are snapped too.
        const bool kept_end = color_kept.empty() || (color_kept[first + k] && color_kept[std::size_t(s.v0)]);
        const bool near_hole =
            !color_kept.empty() && !(color_kept[std::size_t(s.v1)] && color_kept[std::size_t(s.f0)] && color_kept[std::size_t(s.f1)] &&
                                     color_kept[std::size_t(s.w[0])] && color_kept[std::size_t(s.w[1])] &&
                                     color_kept[std::size_t(s.w[2])] && color_kept[std::size_t(s.w[3])]);
        if (kept_end && (far[k] || near_hole)) {
          snapped[first + k] = 1;
          refined.row(Eigen::Index(first + k)) = refined.row(s.v0);
        }
      }
    }
    const std::size_t count = std::size_t(std::count(snapped.begin(), snapped.end(), 1));
    const CodedMask mask = count > 0 ? encodeTrimMaskCheaper(snapped, *Icosphere::get(color_level), color_level) : CodedMask{};
    // At most an eighth of the budget: else the refinement is left as it is.
    const std::size_t budget = limit > r.header_bytes + maskBytes() ? limit - r.header_bytes - maskBytes() : 0;
    if (count > 0 && (limit == 0 || 8 * mask.bytes.size() <= budget)) {
      r.snapped_vertices = count;
      appendMaskBlock(mask, color_level, deferred_blocks);
      r.snap_mask_bytes = deferred_blocks.size() + front_blocks.size() - r.trim_mask_bytes;
    } else if (count > 0 && !kept.empty()) {
      // The decoder will not snap: the trimmed vertices' colour targets are refined as it refines.
      refined.bottomRows(refined.rows() - signal->rows()).setZero();
      for (int j = level; j < color_level; ++j) butterflyRefine(*Icosphere::get(j + 1), j, refined);
    }
  }

  clock.begin("transform", 0.85);
  const std::shared_ptr<const SphericalWavelet> wavelet = SphericalWavelet::get(level);
  // The KLT and the weighted coefficients with or without local frames, each computed once.
  struct Transformed {
    bool ready = false;
    Eigen::Vector3f center;
    std::vector<float> mean;
    std::vector<int16_t> basis;
    std::array<int16_t, 3> rotation{};
    Eigen::MatrixXd coefficients;
  };
  std::array<Transformed, 2> transformed;  // [0] x, y, z details, [1] local frames
  const Eigen::MatrixXd* coefficients = nullptr;
  auto transform = [&](bool local_frames) {
    Transformed& t = transformed[local_frames];
    if (!t.ready) {
      const Klt klt = local_frames ? kltWithGeometryInPlace(*signal, wavelet->integrals(level))
                                   : fitKlt(*signal, wavelet->integrals(level));
      quantiseKlt(klt, header);
      Eigen::RowVectorXd mean = headerMean(header);
      t.center = center.cast<float>();
      if (header.compact()) {
        // Version 2.0 stores no geometry mean: it moves the center, and the geometry is coded
        // about the center as stored (in float).
        t.center = (center + double(header.scale) * klt.mean.head<3>()).cast<float>();
        mean.head<3>() = ((t.center.cast<double>() - center) * inv_scale).transpose();
        std::fill(header.klt_mean.begin(), header.klt_mean.begin() + 3, 0.0f);
      }
      t.mean = header.klt_mean;
      t.basis = header.klt_basis;
      t.rotation = header.geometry_rotation;
      t.coefficients = (signal->rowwise() - mean) * header.kltBasis();
      wavelet->forward(t.coefficients);
      if (local_frames) geometryToLocalFrames(*wavelet, t.coefficients);
      weightCoefficients(*wavelet, local_frames, true, t.coefficients);
      t.ready = true;
    }
    header.flags = uint8_t(local_frames ? header.flags | kFlagLocalFrames : header.flags & ~kFlagLocalFrames);
    header.center = t.center;
    header.klt_mean = t.mean;
    header.klt_basis = t.basis;
    header.geometry_rotation = t.rotation;
    coefficients = &t.coefficients;
  };
  transform(options.frames != DetailFrames::kXyz);

  clock.begin("code", 0.9);
  if (limit > 0 && limit <= r.header_bytes + maskBytes() + 2 * kZerotreeHeaderBytes)
    return Status(ErrorCode::kInvalidArgument, budgetTooSmall(limit, r.header_bytes, split));
  if (!front_blocks.empty()) header.flags |= kFlagTrimMask;
  if (r.snap_mask_bytes > 0) header.flags |= kFlagSnapMask;
  const CoefficientTree tree = buildCoefficientTree(*grid);
  // The file of header `h`: the hole mask, then `coefficient_stream` with the deferred masks after
  // its first P = kDeferral × their size bytes (P as u32 before the coefficients); without the
  // outlier mask (the last deferred block) when `outlier_mask` is false.
  auto withMasks = [&](ContainerHeader h, const std::vector<uint8_t>& coefficient_stream, bool outlier_mask = true) {
    std::vector<uint8_t> stream = front_blocks;
    if (!outlier_mask) h.flags &= uint8_t(~kFlagOutlierMask);
    const std::size_t deferred = deferred_blocks.size() - (outlier_mask ? 0 : r.outlier_mask_bytes);
    h.flags = uint8_t(deferred > 0 ? h.flags | kFlagDeferredMasks : h.flags & ~kFlagDeferredMasks);
    if (deferred == 0) {
      stream.insert(stream.end(), coefficient_stream.begin(), coefficient_stream.end());
      return writeContainer(h, stream.data(), stream.size());
    }
    const std::size_t p = std::min(coefficient_stream.size(), kDeferral * deferred);
    appendU32(stream, uint32_t(p));
    stream.insert(stream.end(), coefficient_stream.begin(), coefficient_stream.begin() + std::ptrdiff_t(p));
    stream.insert(stream.end(), deferred_blocks.begin(), deferred_blocks.begin() + std::ptrdiff_t(deferred));
    stream.insert(stream.end(), coefficient_stream.begin() + std::ptrdiff_t(p), coefficient_stream.end());
    return writeContainer(h, stream.data(), stream.size());
  };
  // The coded channels' stream in at most `budget` bytes (0: down to the precision).
  auto codedStream = [&](std::size_t budget) {
    ZerotreeEncodeOptions coder;
    coder.lowest_threshold = options.precision;
    if (budget > 0) coder.byte_budget = budget;
    ZerotreeStats stats;
    std::vector<uint8_t> stream = encodeZerotree(*coefficients, tree, coder, &stats);
    r.planes = stats.planes;
    return stream;
  };
  // A file of the coded channels alone, of at most `bytes` bytes (0: no limit).
  auto codedFile = [&](std::size_t bytes) {
    const std::size_t overhead = coded_header_bytes + maskBytes();
    return withMasks(header, codedStream(bytes > 0 ? std::max(bytes, overhead + 8) - overhead : 0));
  };

  // Split colour: the file of at most `bytes` bytes (0: no limit) with colour share `share`,
  // given the geometry stream coded for that size. The colour signal is sampled from the input at
  // the positions the decoder gets from the geometry bytes the file will hold.
  const std::shared_ptr<const SphericalWavelet> color_wavelet = SphericalWavelet::get(color_level);
  CoefficientTree color_tree;
  std::vector<Eigen::Vector3d> color_fallback_positions;  // of the resampled geometry, for the trimmed vertices
  if (split) {
    color_tree = color_level == level ? tree : buildCoefficientTree(*Icosphere::get(color_level));
    if (!kept.empty()) {
      color_fallback_positions.resize(color_vertices);
      for (std::size_t v = 0; v < color_vertices; ++v)
        color_fallback_positions[v] = color_level == level ? grid_positions[v]
                                      : center + double(header.scale) * refined.row(Eigen::Index(v)).transpose();
    }
  }
  const double color_precision = (0.25 / 255.0) * std::sqrt(48.0 * M_PI / double(color_vertices));
  auto splitFile = [&](std::size_t bytes, uint16_t share, const std::vector<uint8_t>& geometry) -> Result<std::vector<uint8_t>> {
    const std::size_t budget = bytes > 0 ? bytes - r.header_bytes - maskBytes() : 0;
    const std::size_t geometry_used =
        budget > 0 ? interleavedCounts(budget, share, geometry.size(), budget).geometry : geometry.size();
    // The geometry file without the outlier mask: a target per kept vertex.
    const std::vector<uint8_t> geometry_file =
        withMasks(header, std::vector<uint8_t>(geometry.begin(), geometry.begin() + std::ptrdiff_t(geometry_used)), false);
    DecompressOptions at_color_level;
    at_color_level.level = color_level;
    at_color_level.keep_gaps = true;  // refined as the split file's decoder refines it
    at_color_level.mesh_splats = true;  // positions only
    Result<DecodedSurface> decoded = decompress(geometry_file.data(), geometry_file.size(), at_color_level);
    if (!decoded.ok()) return decoded.status();
    std::vector<Eigen::Vector3d> targets = color_kept.empty() ? decoded->surfels.position : color_fallback_positions;
    if (!color_kept.empty())
      for (std::size_t v = 0, k = 0; v < targets.size(); ++v)
        if (color_kept[v]) targets[v] = decoded->surfels.position[k++];
    const std::vector<Eigen::Vector3d> colors = transferColors(work.position, work.color, targets, color_kept);
    Eigen::MatrixXd color_signal(Eigen::Index(colors.size()), 3);
    for (std::size_t v = 0; v < colors.size(); ++v) color_signal.row(Eigen::Index(v)) = colors[v].transpose();
    ContainerHeader color_header;
    color_header.layout = kLayoutColor;
    quantiseKlt(fitKlt(color_signal, color_wavelet->integrals(color_level)), color_header);
    Eigen::MatrixXd color_coefficients = (color_signal.rowwise() - headerMean(color_header)) * color_header.kltBasis();
    color_wavelet->forward(color_coefficients);
    weightCoefficients(*color_wavelet, false, true, color_coefficients);
    ZerotreeEncodeOptions coder;
    coder.lowest_threshold = color_precision;
    if (budget > 0) coder.byte_budget = budget;
    const std::vector<uint8_t> color_stream = encodeZerotree(color_coefficients, color_tree, coder);

    ContainerHeader full = header;
    full.layout = kLayoutGeometry | kLayoutColor;
    full.flags |= kFlagSplitColor;
    full.klt_mean.insert(full.klt_mean.end(), color_header.klt_mean.begin(), color_header.klt_mean.end());
    full.color_rotation = color_header.geometry_rotation;
    full.klt_basis = compactBasis(header.geometry_rotation, true, full.color_rotation);
    full.color_share = share;
    full.color_level = uint8_t(color_level);
    r.color_level = color_level;
    full.geometry_stream_bytes = uint32_t(geometry.size());
    full.color_stream_bytes = uint32_t(color_stream.size());
    const std::vector<uint8_t> interleaved =
        interleaveStreams(geometry, color_stream, share, budget > 0 ? budget : SIZE_MAX);
    const InterleavedCounts counts = interleavedCounts(interleaved.size(), share, geometry.size(), color_stream.size());
    r.color_share = shareOf(share);
    r.geometry_stream_bytes = counts.geometry;
    r.color_stream_bytes = counts.color;
    return withMasks(full, interleaved);
  };
  const uint16_t fixed_share = quantiseShare(options.color_share >= 0.0 ? options.color_share : 0.25);
  // The file of at most `bytes` bytes (0: down to the precision), split with the fixed share.
  auto encodeAt = [&](std::size_t bytes) -> Result<std::vector<uint8_t>> {
    if (!split) return codedFile(bytes);
    return splitFile(bytes, fixed_share, codedStream(bytes > 0 ? bytes - r.header_bytes - maskBytes() : 0));
  };

  // Local frames gain where the map is good and lose where a crushed part makes the decoder's
  // coarse surface, and so its frames, far from the encoder's, and a prefix's coarser surface
  // the more: with DetailFrames::kAuto, code the coded channels both ways at `trial` bytes and
  // keep the one whose file and quarter prefix have the lower product of their errors.
  auto chooseFrames = [&](std::size_t trial) -> Status {
    if (options.frames != DetailFrames::kAuto) return Status();
    auto score = [&](bool local_frames) -> Result<double> {
      transform(local_frames);
      const std::vector<uint8_t> file = codedFile(trial);
      Result<double> whole = surfaceError(*prepared.metrics, file, D2Normals::kOwn, as_put_out);
      if (!whole.ok()) return whole.status();
      const std::size_t quarter = file.size() / 4;
      constexpr double kTiny = 1e-300;  // a perfect reconstruction (a constant-geometry test) has log −∞
      if (quarter < coded_header_bytes + maskBytes() + 2 * kZerotreeHeaderBytes + 16) return std::log(std::max(*whole, kTiny));
      Result<double> prefix =
          surfaceError(*prepared.metrics, std::vector<uint8_t>(file.begin(), file.begin() + std::ptrdiff_t(quarter)),
                       D2Normals::kOwn, as_put_out);
      if (!prefix.ok()) return prefix.status();
      return std::log(std::max(*whole, kTiny)) + std::log(std::max(*prefix, kTiny));
    };
    Result<double> local_score = score(true);
    if (!local_score.ok()) return local_score.status();
    Result<double> xyz_score = score(false);
    if (!xyz_score.ok()) return xyz_score.status();
    transform(*local_score < *xyz_score);
    return Status();
  };
  // The trial size: the rate (for max_error 1 bit per surfel); with split colour, the geometry's
  // part of it at that share.
  auto framesTrial = [&](uint16_t share) {
    const std::size_t trial = limit > 0 ? limit : std::max(r.header_bytes + maskBytes() + 64, n / 8);
    if (!split) return trial;
    return coded_header_bytes + maskBytes() +
           std::size_t(double(trial - r.header_bytes - maskBytes()) * (1.0 - shareOf(share)));
  };
  const bool automatic_split = split && options.color_share < 0.0 && limit > 0 && !(options.max_error > 0.0);
  if (!automatic_split)
    if (Status s = chooseFrames(framesTrial(fixed_share)); !s.ok()) return s;
  // What the report says of one candidate file, kept while other candidates are tried.
  struct Candidate {
    bool local_frames = false;
    double color_share = 0.0;
    std::size_t geometry_stream_bytes = 0, color_stream_bytes = 0;
    int planes = 0;
  };
  auto describe = [&] {
    return Candidate{(header.flags & kFlagLocalFrames) != 0, r.color_share, r.geometry_stream_bytes, r.color_stream_bytes,
                     r.planes};
  };
  auto restore = [&](const Candidate& c) {
    transform(c.local_frames);
    r.color_share = c.color_share;
    r.geometry_stream_bytes = c.geometry_stream_bytes;
    r.color_stream_bytes = c.color_stream_bytes;
    r.planes = c.planes;
  };
  // A file's distortion: the D2 MSE in peak² units (the larger direction) and, with split colour,
  // color_importance × the Y MSE (the larger direction): the automatic split's D.
  auto distortionOfSurface = [&](const SurfelSet& decoded) -> Result<double> {
    Result<PointMetrics> m = prepared.metrics->against(decoded);
    if (!m.ok()) return m.status();
    const double d2 = symmetricD2(*m) / (m->peak * m->peak);
    return split ? d2 + options.color_importance * std::max(m->ref_to_test.y_mse, m->test_to_ref.y_mse) : d2;
  };
  auto distortionOf = [&](const std::vector<uint8_t>& candidate) -> Result<double> {
    Result<DecodedSurface> decoded = decompress(candidate.data(), candidate.size(), positions_only);
    if (!decoded.ok()) return decoded.status();
    return distortionOfSurface(decoded->surfels);
  };
  // The outlier mask (a departure from the paper, FORMAT.md §3.4). Where the map crushed a part of
  // the surface, grid edges span it and decoded vertices land far off the surface, and a few of
  // them dominate D2. The encoder decodes its file; the candidates are the kept vertices farther
  // than trim_factor × the nearest surfel's radius from every surfel or more than that radius off
  // its tangent plane, and those whose removal lowers D2 are flagged, most gain first, as many as
  // a mask of at most 1/32 of the budget holds. The file is then coded again with the mask, and
  // the decoder drops those vertices.
  const int surface_level = split ? color_level : level;
  const std::vector<uint8_t>& surface_kept = split ? color_kept : kept;
  auto addOutlierMask = [&](const std::vector<Eigen::Vector3d>& positions, std::size_t file_bytes) {
    const std::vector<uint8_t> far = farFromSurfels(work, surfel_tree, positions, options.trim_factor, 1.0);
    const std::vector<uint32_t> chosen = outliersByGain(work, surfel_tree, positions, far);
    std::vector<std::size_t> vertex_of;  // decoded point → grid vertex
    vertex_of.reserve(positions.size());
    for (std::size_t v = 0; v < Icosphere::vertexCount(surface_level); ++v)
      if (surface_kept.empty() || surface_kept[v]) vertex_of.push_back(v);
    // Without a limit (max_error codes the full file first), the budget is the file's.
    const std::size_t bytes = limit > 0 ? limit : file_bytes;
    const std::size_t budget = bytes > r.header_bytes + maskBytes() ? bytes - r.header_bytes - maskBytes() : 0;
    for (std::size_t count = chosen.size(); count > 0; count /= 2) {
      std::vector<uint8_t> flags(Icosphere::vertexCount(surface_level), 0);
      for (std::size_t k = 0; k < count; ++k) flags[vertex_of[chosen[k]]] = 1;
      std::vector<uint8_t> block;
      appendMaskBlock(encodeTrimMaskCheaper(flags, *Icosphere::get(surface_level), surface_level), surface_level, block);
      if (32 * block.size() > budget) continue;
      deferred_blocks.insert(deferred_blocks.end(), block.begin(), block.end());
      header.flags |= kFlagOutlierMask;
      r.outlier_vertices = count;
      r.outlier_mask_bytes = block.size();
      return true;
    }
    return false;
  };
  // Codes `current` (of distortion `before`; < 0: not known) again with the outlier mask, `recode`
  // giving the same file with the masks as they now are, and keeps the result where its
  // distortion is lower (the mask's bytes come out of the coefficients'); returns the distortion
  // of the file kept.
  auto maskOutliers = [&](std::vector<uint8_t>& current, double before, const auto& recode) -> Result<double> {
    if (!options.drop_outliers) return before;
    clock.begin("outlier mask", 0.95);
    const Candidate unmasked = describe();
    Result<DecodedSurface> decoded = decompress(current.data(), current.size(), positions_only);
    if (!decoded.ok()) return decoded.status();
    if (!addOutlierMask(decoded->surfels.position, current.size())) return before;
    if (before < 0.0) {
      Result<double> d = distortionOfSurface(decoded->surfels);
      if (!d.ok()) return d.status();
      before = *d;
    }
    Result<std::vector<uint8_t>> with_mask = recode();
    if (!with_mask.ok()) return with_mask.status();
    Result<double> after = distortionOf(*with_mask);
    if (!after.ok()) return after.status();
    if (*after < before) {
      current = std::move(*with_mask);
      return *after;
    }
    deferred_blocks.resize(deferred_blocks.size() - r.outlier_mask_bytes);
    header.flags &= uint8_t(~kFlagOutlierMask);
    r.outlier_vertices = r.outlier_mask_bytes = 0;
    restore(unmasked);
    return before;
  };
  std::vector<uint8_t> file;
  if (options.max_error > 0.0) {
    // The embedded stream makes every size a valid file: bisect the size (in log steps of 1 %)
    // for the smallest whose decoded surface has E_RMS ≤ max_error.
    clock.begin("rate search", 0.9);
    Result<MlsReference> reference = MlsReference::prepare(work);
    if (!reference.ok()) return reference.status();
    auto errorOf = [&](const std::vector<uint8_t>& candidate) -> Result<double> {
      ++r.rate_search_steps;
      Result<DecodedSurface> decoded = decompress(candidate.data(), candidate.size(), as_put_out);
      if (!decoded.ok()) return decoded.status();
      Result<MlsError> e = reference->against(decoded->surfels);
      if (!e.ok()) return e.status();
      return e->e_rms;
    };
    Result<std::vector<uint8_t>> full_file = encodeAt(0);
    if (!full_file.ok()) return full_file.status();
    file = std::move(*full_file);
    if (Result<double> d = maskOutliers(file, -1.0, [&] { return encodeAt(0); }); !d.ok()) return d.status();
    Result<double> full_error = errorOf(file);
    if (!full_error.ok()) return full_error.status();
    r.e_rms = *full_error;
    r.max_error_met = *full_error <= options.max_error;
    if (r.max_error_met) {
      std::size_t hi = file.size(), lo = r.header_bytes + maskBytes() + 2 * kZerotreeHeaderBytes + 8;
      std::vector<uint8_t> best = std::move(file);
      Candidate kept_report = describe();
      while (hi > lo + std::max<std::size_t>(1, lo / 100)) {
        // Strictly inside (the loop leaves hi − lo ≥ 2): the rounded-down geometric mean of two
        // near sizes can equal lo, which would never end the search.
        const std::size_t mid = std::clamp(std::size_t(std::sqrt(double(lo) * double(hi))), lo + 1, hi - 1);
        Result<std::vector<uint8_t>> candidate = encodeAt(mid);
        if (!candidate.ok()) return candidate.status();
        Result<double> e = errorOf(*candidate);
        if (e.ok() && *e <= options.max_error) {
          hi = mid;
          best = std::move(*candidate);
          r.e_rms = *e;
          kept_report = describe();
        } else {
          lo = mid;
        }
      }
      restore(kept_report);
      file = std::move(best);
    }
  } else if (automatic_split) {
    // The automatic split: a local search on a ladder of shares from the three fixed ones. Each
    // candidate is the file --color-share would give (frames chosen at its geometry's size).
    clock.begin("color split", 0.92);
    const std::size_t budget = limit - r.header_bytes - maskBytes();
    static constexpr double kLadder[] = {0.02, 0.03, 0.05, 0.07, 0.1, 0.14, 0.18, 0.25, 0.3,
                                         0.35, 0.42, 0.5,  0.6,  0.7, 0.8, 0.9};
    constexpr int kRungs = int(sizeof kLadder / sizeof kLadder[0]);
    std::array<double, kRungs> distortion;
    distortion.fill(-1.0);
    int best = -1;
    Candidate kept_report;
    auto trial = [&](int rung) -> Status {
      if (rung < 0 || rung >= kRungs || distortion[std::size_t(rung)] >= 0.0) return Status();
      const uint16_t share = quantiseShare(kLadder[rung]);
      if (Status s = chooseFrames(framesTrial(share)); !s.ok()) return s;
      Result<std::vector<uint8_t>> candidate = splitFile(limit, share, codedStream(budget));
      if (!candidate.ok()) return candidate.status();
      Result<double> d = distortionOf(*candidate);
      if (!d.ok()) return d.status();
      distortion[std::size_t(rung)] = *d;
      ++r.split_trials;
      if (best < 0 || distortion[std::size_t(rung)] < distortion[std::size_t(best)]) {
        best = rung;
        file = std::move(*candidate);
        kept_report = describe();
        r.split_distortion = distortion[std::size_t(rung)];
      }
      return Status();
    };
    for (double start : {0.1, 0.25, 0.5})
      if (Status s = trial(int(std::find(kLadder, kLadder + kRungs, start) - kLadder)); !s.ok()) return s;
    for (int centre = -1; centre != best;) {
      centre = best;
      for (int rung : {centre - 1, centre + 1})
        if (Status s = trial(rung); !s.ok()) return s;
    }
    restore(kept_report);  // the report describes the file kept, not the last one tried
    Result<double> d = maskOutliers(file, r.split_distortion, [&] {
      return splitFile(limit, quantiseShare(kLadder[best]), codedStream(limit - r.header_bytes - maskBytes()));
    });
    if (!d.ok()) return d.status();
    r.split_distortion = *d;
  } else {
    Result<std::vector<uint8_t>> fixed = encodeAt(limit);
    if (!fixed.ok()) return fixed.status();
    file = std::move(*fixed);
    if (Result<double> d = maskOutliers(file, -1.0, [&] { return encodeAt(limit); }); !d.ok()) return d.status();
  }
  r.local_frames = (header.flags & kFlagLocalFrames) != 0;
  r.stream_bytes = file.size() - r.header_bytes;
  r.bytes = file.size();
  r.bits_per_surfel = 8.0 * double(file.size()) / double(n);
  return file;
}

// The automatic grid level (CompressOptions::level_offset unset). Candidates: J, the first level
// with more vertices than surfels, J − 1 and J − 2; J + 1 when J beat both and its grid has at
// most kMaxVerticesPerSurfel vertices per surfel and at most kMaxTrialVertices (J + 1 is the
// dearest trial, and coarser grids are cheap). The score is not unimodal in the level: the bunny
// at 0.17 bpp scores best on J − 2, then J, then J − 1. Each is coded as the file's geometry
// would be (at the geometry's part of the budget, with the fixed colour share 0.25 when the
// share is automatic), decoded and scored by E_RMS² · D2 MSE: the geometric mean of the paper's
// measure and pc_error's, so that a dB of either counts the same; a finer level must lower the
// score's log by kLevelSearchStep per level (codec.h). The area warp is judged on the J grid
// (warped and unwarped map) and the levels are tried with the winner; when a coarser level wins,
// coded or refined (below J), the other map is tried on it too. Returns the best level, with its
// trial file and report when the trial was the whole file (no split colour).
// E_RMS costs more with larger sets and far more where a crushed map piles decoded points up (20 s
// for one trial on the armadillo surfelized at 134k), so compress searches only inputs of at most
// kMaxSearchSurfels whose J grid has at most kMaxTrialVertices.
constexpr double kMaxVerticesPerSurfel = 8.0;
constexpr double kLevelSearchShare = 0.25;  // the colour share the search assumes when the share is automatic
constexpr std::size_t kMaxTrialVertices = 200000;
constexpr std::size_t kMaxSearchSurfels = 100000;
constexpr int kSearchBelow = 2;  // the search's levels: J − kSearchBelow … J + kSearchAbove
constexpr int kSearchAbove = 1;
// Whether the level search may code `level` for a set whose J is `base`.
bool searchConsiders(int level, int base) {
  return level >= std::max(base - kSearchBelow, 1) && level <= std::min(base + kSearchAbove, kMaxLevel) &&
         Icosphere::vertexCount(level) <= kMaxTrialVertices;
}
struct LevelChoice {
  int level = 0;
  std::vector<uint8_t> file;  // empty: code the file at `level`
  CompressReport report;
  double score = 0.0;         // of the level's trial file (surfaceScore), decoded at `level`
  std::optional<double> refined_score;  // of that file decoded one level finer, where the search scored it
  // The best of the levels below J decoded one level finer, as the refinement hint would put them
  // out, by the same key (level 0: none scored). The winner above gets its hint afterwards.
  struct Refined {
    int level = 0;
    std::vector<uint8_t> file;
    CompressReport report;
    double score = 0.0;
  } refined;
};
Result<double> refinedScore(Prepared& prepared, const std::vector<uint8_t>& file, int level, Optimize optimize);
Status setRefineFlag(std::vector<uint8_t>& file, CompressReport& r);
Result<LevelChoice> chooseLevel(Prepared& prepared, const CompressOptions& options, std::size_t limit,
                                CompressReport& r) {
  const SurfelSet& work = prepared.work;
  const std::size_t n = work.size();
  const bool split = splitColour(options, work);
  // The trials are geometry-only: with split colour they are decoded as the split file's decoder
  // puts its geometry out, keeping the gap vertices.
  DecompressOptions as_put_out;
  as_put_out.keep_gaps = split;
  CompressOptions geometry = options;
  geometry.progress = nullptr;
  if (split) {
    const double share = options.color_share >= 0.0 ? options.color_share : kLevelSearchShare;
    const std::size_t header = headerBytes(n, true, true);
    geometry.color = false;
    geometry.bits_per_surfel = 0.0;
    geometry.bytes = headerBytes(n, false, false) + std::size_t(double(limit > header ? limit - header : 0) * (1.0 - share));
  }
  const int base = gridLevelFor(n, 0);
  LevelChoice best;
  double best_key = std::numeric_limits<double>::infinity();  // score + kLevelSearchStep · level
  double refined_key = best_key;                                // of best.refined
  std::vector<std::pair<int, bool>> tried;  // (level, area warp used) of every trial
  // Keeps a refined candidate (its file decoded one level finer scored `score`) where its key is
  // the lowest so far.
  auto offerRefined = [&](int level, const std::vector<uint8_t>& file, const CompressReport& report, double score) {
    if (!(score + kLevelSearchStep * level < refined_key)) return;
    refined_key = score + kLevelSearchStep * level;
    best.refined = {level, file, report, score};
  };
  // Scores `level` and keeps it if it is the best so far. A level other than the base that
  // cannot be coded is skipped; the base level's failure is the caller's.
  auto trial = [&](int level) -> Status {
    tried.emplace_back(level, r.area_warp_used);
    CompressReport report = r;
    report.stages.clear();
    StageClock trial_clock(report.stages, nullptr);
    Result<std::vector<uint8_t>> file = encodeOnGrid(prepared, level, geometry, report, trial_clock, split);
    if (!file.ok()) return level == base ? file.status() : Status();
    ++r.level_trials;
    Result<DecodedSurface> decoded = decompress(file->data(), file->size(), as_put_out);
    if (!decoded.ok()) return decoded.status();
    Result<double> score = surfaceScore(prepared, decoded->surfels, options.optimize);
    if (!score.ok()) return score.status();
    // Below J the file is also scored as the refinement hint would decode it (one level finer, at
    // most J's vertices), so that what the files will put out is compared: scoring by E_RMS alone,
    // the bunny's level-4 file at 0.25 bpp lost to level 5 (1.09e-2) and refined beats it
    // (8.56e-3). Kept apart from the search's best, which decides whether J + 1 is tried and
    // whose own hint is scored after the search (J's refined decode is the dearest).
    std::optional<double> refined_score;
    if (!split && options.refine_hint && report.channels == 3 && level < base) {
      Result<double> refined = refinedScore(prepared, *file, level, options.optimize);
      if (!refined.ok()) return refined.status();
      refined_score = *refined;
      offerRefined(level, *file, report, *refined);
    }
    const double key = *score + kLevelSearchStep * level;
    if (key < best_key) {
      best_key = key;
      best.score = *score;
      best.refined_score = refined_score;
      best.level = level;
      best.file = split ? std::vector<uint8_t>{} : std::move(*file);
      best.report = std::move(report);
    }
    return Status();
  };
  // Codes `level` with the other map (warped or as it is) and keeps that map where it scores better.
  auto tryOtherMap = [&](int level) -> Status {
    const double kept_key = best_key;
    const bool kept_warp = r.area_warp_used;
    std::swap(prepared.map.sphere, prepared.unwarped);
    r.area_warp_used = !kept_warp;
    if (Status s = trial(level); !s.ok()) return s;
    if (!(best_key < kept_key)) {
      std::swap(prepared.map.sphere, prepared.unwarped);
      r.area_warp_used = kept_warp;
    }
    return Status();
  };
  if (Status s = trial(base); !s.ok()) {
    // The trial's budget is the geometry's share of the user's: the error names the user's.
    if (!split || s.code() != ErrorCode::kInvalidArgument) return s;
    return Status(ErrorCode::kInvalidArgument,
                  "compress: a budget of " + std::to_string(limit) +
                      " bytes is too small for geometry and colour in streams of their own: the geometry's share (" +
                      std::to_string(geometry.bytes) + " bytes, with a geometry-only header) does not hold its header, "
                      "masks and first bytes; --no-color codes the geometry alone");
  }
  // The area warp against the map as it is, on the J grid; the rest of the search keeps the winner.
  if (!prepared.unwarped.empty()) {
    if (Status s = tryOtherMap(base); !s.ok()) return s;
  }
  // Optimising D2 alone, the search goes on below J − kSearchBelow down to level 1: D2 rewards
  // few accurate points, and those trials are cheap (the bunny's 0.06 bpp file: J and J + 1 beat
  // J − 1 and J − 2, level 2 beats them all).
  for (int coarser = base - 1; coarser >= 1; --coarser) {
    if (!searchConsiders(coarser, base) && options.optimize != Optimize::kD2) break;
    if (Status s = trial(coarser); !s.ok()) return s;
  }
  for (int finer = base + 1; finer <= base + kSearchAbove && best.level == finer - 1; ++finer) {
    if (!searchConsiders(finer, base) ||
        double(Icosphere::vertexCount(finer)) > kMaxVerticesPerSurfel * double(n))
      break;
    // Where the finer level wins, the level it beat, refined (its hint, which compress scores for
    // the winner only), is a candidate too: scored by E_RMS, the lion at 2 bpp took level 6
    // (4.13e-3) where level 5 refined gives 3.88e-3. Its file is kept aside for that.
    std::optional<LevelChoice::Refined> beaten;
    if (!split && options.refine_hint && best.report.channels == 3) beaten = {best.level, best.file, best.report, 0.0};
    if (Status s = trial(finer); !s.ok()) return s;
    if (best.level == finer && beaten) {
      Result<double> refined = refinedScore(prepared, beaten->file, beaten->level, options.optimize);
      if (!refined.ok()) return refined.status();
      offerRefined(beaten->level, beaten->file, beaten->report, *refined);
    }
  }
  // Codes `level` on the warped map or the map as it is, unless that pair was tried.
  auto tryMap = [&](int level, bool warped) -> Status {
    if (std::find(tried.begin(), tried.end(), std::pair{level, warped}) != tried.end()) return Status();
    return r.area_warp_used == warped ? trial(level) : tryOtherMap(level);
  };
  // The warp was judged on the J grid; on another level the other map may be the better.
  // Optimising one measure alone, J + 1 is tried on the other map too (the balanced search spares
  // its dearest trial, 3 s of the bunny's search): max-planck at 0.06 bpp scored by E_RMS took the
  // warp on J, lost with it on J + 1 (7.42e-3) and kept level 5 refined (7.37e-3), where J + 1
  // unwarped gives 6.78e-3.
  if (!prepared.unwarped.empty() && options.optimize != Optimize::kBalanced) {
    const auto finer = std::find_if(tried.begin(), tried.end(), [&](const auto& t) { return t.first == base + 1; });
    if (finer != tried.end()) {
      if (Status s = tryMap(base + 1, !finer->second); !s.ok()) return s;
    }
  }
  // A coarser level that won, coded or refined (by the keys so far; the winner's own hint is scored
  // later): the armadillo at 1 bpp scored by E_RMS took level 4 refined, on the other map.
  if (!prepared.unwarped.empty() && best.level < base) {
    if (Status s = tryMap(best.level, !r.area_warp_used); !s.ok()) return s;
  }
  if (!prepared.unwarped.empty() && best.refined.level > 0 && refined_key < best_key) {
    if (Status s = tryMap(best.refined.level, !best.refined.report.area_warp_used); !s.ok()) return s;
  }
  return best;
}

// The refinement hint (CompressOptions::refine_hint) asks the decoder to put a geometry-only file
// out one level finer; the encoder sets it where that output scores lower. refinedScore is the
// score of the file of level `level` decoded so.
Result<double> refinedScore(Prepared& prepared, const std::vector<uint8_t>& file, int level, Optimize optimize) {
  DecompressOptions finer;
  finer.level = level + 1;
  Result<DecodedSurface> refined = decompress(file.data(), file.size(), finer);
  if (!refined.ok()) return refined.status();
  return surfaceScore(prepared, refined->surfels, optimize);
}

// Sets the header's kFlagRefine (the header rewritten, the stream unchanged).
Status setRefineFlag(std::vector<uint8_t>& file, CompressReport& r) {
  Result<ContainerView> view = readContainer(file.data(), file.size());
  if (!view.ok()) return view.status();
  ContainerHeader header = view->header;
  header.minor = kFormatMinor;
  header.flags |= kFlagRefine;
  file = writeContainer(header, view->stream, view->stream_available);
  r.refine = true;
  return Status();
}

}  // namespace

Result<std::vector<uint8_t>> compress(const SurfelSet& surfels, const CompressOptions& options,
                                      CompressReport* report) {
  CompressReport local;
  CompressReport& r = report ? *report : local;
  r = CompressReport{};
  StageClock clock(r.stages, options.progress);
  const std::size_t n = surfels.size();
  if (n < 32) return Status(ErrorCode::kInvalidArgument, "compress: needs at least 32 surfels, got " + std::to_string(n));
  r.surfels_in = n;

  clock.begin("attributes", 0.0);
  SurfelSet work = surfels;
  if (!work.hasNormals() || !work.hasRadii()) {
    if (Status s = completeAttributes(work); !s.ok()) return s;
  }
  Eigen::Vector3d lo = work.position[0], hi = work.position[0];
  for (const Eigen::Vector3d& p : work.position) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const bool split_input = splitColour(options, work);
  if (split_input && !(options.color_share < 1.0))
    return Status(ErrorCode::kInvalidArgument, "compress: the colour share must be below 1 (negative: automatic)");
  if (split_input && !(options.color_importance >= 0.0))
    return Status(ErrorCode::kInvalidArgument, "compress: the colour importance must not be negative");
  if (options.snap_plane_factor && !(*options.snap_plane_factor > 0.0 && std::isfinite(*options.snap_plane_factor)))
    return Status(ErrorCode::kInvalidArgument, "compress: the snap reach must be positive and finite");
  if (!((hi - lo).norm() > 0.0)) return Status(ErrorCode::kInvalidArgument, "compress: all surfels are at one point");
  clock.begin("map", 0.05);
  Result<SphereMap> map = SphereMap{};
  if (options.sphere.empty()) {
    MappingOptions mapping = options.mapping;
    mapping.topology = false;  // wanted only as the evidence of a map that stays folded
    if (!options.measure_map_quality) mapping.error_samples = 0;
    if (options.progress)
      mapping.progress = [&](const std::string& step, double done) { options.progress("map: " + step, 0.05 + 0.55 * done); };
    map = mapToSphere(work, mapping, &r.mapping);
    if (!map.ok()) return map.status();
  } else {
    if (options.sphere.size() != n)
      return Status(ErrorCode::kInvalidArgument, "compress: the given map has " + std::to_string(options.sphere.size()) +
                                                     " points for " + std::to_string(n) + " surfels");
    for (const Eigen::Vector3d& u : options.sphere)
      if (!u.allFinite() || !(u.norm() > 0.0))
        return Status(ErrorCode::kInvalidArgument, "compress: the given map has a non-finite or zero point");
    map->sphere = options.sphere;
    for (Eigen::Vector3d& u : map->sphere) u.normalize();
  }
  std::vector<Eigen::Vector3d> unwarped;
  if (options.area_warp > 0.0) {
    clock.begin("area warp", 0.6);
    std::vector<double> area(n);
    for (std::size_t i = 0; i < n; ++i) area[i] = work.radius[i] * work.radius[i];
    AreaWarpOptions warp;
    warp.length = options.area_warp;
    AreaWarpReport warp_report;
    unwarped = map->sphere;
    warpToEvenArea(area, map->sphere, warp, &warp_report);
    r.area_warp_used = true;
    r.area_warp_steps = warp_report.steps;
    r.area_warp_halvings = warp_report.halvings;
    r.area_spread_before = warp_report.density_spread_before;
    r.area_spread_after = warp_report.density_spread_after;
  }

  Prepared prepared{std::move(work), lo, hi, std::move(*map), std::move(unwarped), std::nullopt, std::nullopt};
  Result<PointMetricsReference> metrics = PointMetricsReference::prepare(prepared.work);
  if (!metrics.ok()) return metrics.status();
  prepared.metrics = std::move(*metrics);
  const std::size_t limit = byteLimit(options, n);
  // Checked here, against the user's budget: the level search codes trials in budgets of its own.
  const bool split = splitColour(options, prepared.work);
  const std::size_t header_bytes = headerBytes(n, options.color && prepared.work.hasColors(), split);
  if (limit > 0 && limit <= header_bytes + 2 * kZerotreeHeaderBytes)
    return Status(ErrorCode::kInvalidArgument, budgetTooSmall(limit, header_bytes, split));
  int level = gridLevelFor(n, options.level_offset.value_or(0));
  const bool level_search = !options.level_offset && limit > 0 && !(options.max_error > 0.0) && n <= kMaxSearchSurfels &&
                            Icosphere::vertexCount(level) <= kMaxTrialVertices;
  if (level_search) {
    clock.begin("level search", 0.62);
    Result<LevelChoice> choice = chooseLevel(prepared, options, limit, r);
    if (!choice.ok()) return choice.status();
    level = choice->level;
    if (!choice->file.empty()) {
      // The trial was the file itself: keep it, with its report (its stages are in the search's).
      clock.finish();
      const int trials = r.level_trials;
      auto adopt = [&](CompressReport& trial_report) {
        std::vector<StageTime> stages = std::move(r.stages);
        r = std::move(trial_report);
        r.stages = std::move(stages);
        r.level_trials = trials;
      };
      adopt(choice->report);
      std::vector<uint8_t> file = std::move(choice->file);
      double key = choice->score + kLevelSearchStep * level;
      if (options.refine_hint && r.channels == 3 && level < kMaxLevel &&
          Icosphere::vertexCount(level + 1) <= kMaxTrialVertices) {
        std::optional<double> refined = choice->refined_score;
        if (!refined) {
          StageClock refine_clock(r.stages, options.progress);
          refine_clock.begin("refine hint", 0.98);
          Result<double> score = refinedScore(prepared, file, level, options.optimize);
          if (!score.ok()) return score.status();
          refined = *score;
          refine_clock.finish();
        }
        if (*refined < choice->score) {
          if (Status s = setRefineFlag(file, r); !s.ok()) return s;
          key = *refined + kLevelSearchStep * level;
        }
      }
      LevelChoice::Refined& alternative = choice->refined;
      if (alternative.level > 0 && alternative.score + kLevelSearchStep * alternative.level < key) {
        adopt(alternative.report);
        level = alternative.level;
        file = std::move(alternative.file);
        if (Status s = setRefineFlag(file, r); !s.ok()) return s;
      }
      if (options.progress) options.progress("done", 1.0);
      return file;
    }
  }
  prepared.unwarped = {};
  Result<std::vector<uint8_t>> file = encodeOnGrid(prepared, level, options, r, clock);
  if (!file.ok()) return file.status();
  // Codes the file again with `other` options on `other_level` and keeps it when the automatic
  // split's distortion is lower; the report counts every trial. A candidate that cannot be coded
  // (the budget does not hold its header and masks) is skipped: the file in hand stands.
  auto keepIfBetter = [&](const char* stage, const CompressOptions& other, int other_level) {
    clock.begin(stage, 0.95);
    CompressReport other_report = r;
    std::vector<StageTime> other_stages;
    StageClock other_clock(other_stages, nullptr);
    Result<std::vector<uint8_t>> other_file = encodeOnGrid(prepared, other_level, other, other_report, other_clock);
    if (!other_file.ok()) return;
    r.split_trials = other_report.split_trials;
    if (other_report.split_distortion < r.split_distortion) {
      other_report.stages = std::move(r.stages);
      r = std::move(other_report);
      file = std::move(other_file);
      level = other_level;
    }
  };
  const bool automatic_split = r.split_color && r.split_trials > 0;
  std::vector<int> coded_levels{level};  // the geometry levels coded with the automatic split
  const int base = gridLevelFor(n, 0);
  auto searched = [&](int l) { return searchConsiders(l, base); };
  // The level search weighs the geometry alone, at the colour share kLevelSearchShare when the
  // share is automatic. Where the split then gave colour much more (less), the geometry has less
  // (more) of the budget than the search assumed, and the next coarser (finer) level the search
  // considers is coded with the automatic split too; the lowest distortion is kept. Where it gave
  // colour much less, the coarser level is coded too: the geometry on the searched level may be
  // what left colour so little (the chameleon at 2 bpp took share 0.07 on level 5, combined
  // 41.44 dB, and scores 41.97 with share 0.5 on level 4).
  constexpr double kShareTolerance = 0.1;
  if (automatic_split && level_search) {
    std::vector<int> others;
    if (r.color_share > kLevelSearchShare + kShareTolerance) others = {level - 1};
    if (r.color_share < kLevelSearchShare - kShareTolerance) others = {level + 1, level - 1};
    for (int other : others) {
      if (!searched(other)) continue;
      keepIfBetter("color split on the next level", options, other);
      coded_levels.push_back(other);
    }
  }
  // The automatic colour level: where the colour stream holds at least a bit per vertex of its
  // grid, the file is coded again with the colour a level finer, and the lower distortion is kept.
  const int finer_offset = r.color_level + 1 - level;
  if (automatic_split && !options.color_level_offset && finer_offset <= 2 && r.color_level < kMaxLevel &&
      8 * r.color_stream_bytes >= Icosphere::vertexCount(r.color_level)) {
    CompressOptions finer = options;
    finer.color_level_offset = finer_offset;
    keepIfBetter("finer colour", finer, level);
  }
  // The automatic snap reach: a file with a snap mask is coded again with the coarser reach.
  if (automatic_split && !options.snap_plane_factor && r.snapped_vertices > 0) {
    CompressOptions coarser_snap = options;
    coarser_snap.snap_plane_factor = kCoarseSnapPlaneFactor;
    coarser_snap.color_level_offset = r.color_level - level;
    keepIfBetter("coarser snap", coarser_snap, level);
  }
  // A split file whose geometry level is below its colour level decodes to the colour grid, its
  // vertices above the geometry's level refined from it. Where the levels are automatic and the
  // colour grid's own level has not been coded, the geometry is coded on it too (colour at offset
  // 0), and the lower distortion kept.
  const int color_grid_level = r.color_level;
  if (automatic_split && level_search && !options.color_level_offset && color_grid_level > level &&
      std::find(coded_levels.begin(), coded_levels.end(), color_grid_level) == coded_levels.end() &&
      searched(color_grid_level)) {
    CompressOptions on_color_grid = options;
    on_color_grid.color_level_offset = 0;
    keepIfBetter("geometry on the colour grid", on_color_grid, color_grid_level);
  }
  if (r.split_color && r.color_level > level) {
    // What the refinement does to the geometry: D2 of the decoded surface against that of the
    // geometry grid alone (the same file decoded at its level), on pc_error's normals.
    clock.begin("geometry check", 0.98);
    Result<double> decoded_d2 = surfaceError(*prepared.metrics, *file, D2Normals::kTransferred);
    if (!decoded_d2.ok()) return decoded_d2.status();
    DecompressOptions at_geometry_level;
    at_geometry_level.level = level;
    Result<double> grid_d2 = surfaceError(*prepared.metrics, *file, D2Normals::kTransferred, at_geometry_level);
    if (!grid_d2.ok()) return grid_d2.status();
    constexpr double kTiny = 1e-300;  // a perfect grid (a constant-geometry test) does not divide by 0
    r.geometry_d2_loss_db = 10.0 * std::log10(std::max(*decoded_d2, kTiny) / std::max(*grid_d2, kTiny));
  }
  clock.finish();
  if (options.progress) options.progress("done", 1.0);
  return file;
}

Result<DecodedSurface> decompress(const uint8_t* data, std::size_t size, const DecompressOptions& options,
                                  DecompressReport* report) {
  DecompressReport local;
  DecompressReport& r = report ? *report : local;
  r = DecompressReport{};
  StageClock clock(r.stages, nullptr);
  clock.begin("decode", 0.0);
  size = std::min(size, options.max_bytes);
  Result<ContainerView> view = readContainer(data, size);
  if (!view.ok()) return view.status();
  const ContainerHeader& header = view->header;
  const int coded_level = header.level;
  r.format_major = header.major;
  r.format_minor = header.minor;
  r.coded_level = coded_level;
  r.surfels_in = header.surfel_count;
  r.color = (header.layout & kLayoutColor) || (header.flags & kFlagSplitColor);
  r.split_color = (header.flags & kFlagSplitColor) != 0;
  r.color_share = r.split_color ? shareOf(header.color_share) : 0.0;
  r.color_level = r.split_color ? header.color_level : 0;
  r.local_frames = (header.flags & kFlagLocalFrames) != 0;
  r.truncated = view->truncated;
  r.bytes_read = view->header_size + view->stream_available;
  const int channels = header.channels();
  const bool split = (header.flags & kFlagSplitColor) != 0;
  const int color_level = split ? header.color_level : coded_level;
  const int level = options.level >= 0 ? options.level
                    : std::min(std::max(coded_level, color_level) + ((header.flags & kFlagRefine) ? 1 : 0), kMaxLevel);
  if (level > kMaxLevel)
    return Status(ErrorCode::kInvalidArgument, "decompress: level " + std::to_string(level) + " exceeds " +
                                                   std::to_string(kMaxLevel));
  // The header alone sets the work (a level-10 grid: 10.5M vertices, seconds and gigabytes), so
  // every grid is held to the caller's limit before it is built.
  auto withinLimit = [&](int grid_level, const std::string& what) -> Status {
    const std::size_t vertices = Icosphere::vertexCount(grid_level);
    if (vertices <= options.max_surfels) return Status();
    return Status(ErrorCode::kCountTooLarge, what + " (level " + std::to_string(grid_level) + ") has " +
                                                 std::to_string(vertices) + " vertices, over the limit of " +
                                                 std::to_string(options.max_surfels) + " surfels");
  };
  if (Status s = withinLimit(coded_level, "the coded grid"); !s.ok()) return s;
  if (Status s = withinLimit(color_level, "the colour grid"); !s.ok()) return s;
  if (Status s = withinLimit(level, "the output grid"); !s.ok()) return s;
  const std::shared_ptr<const Icosphere> coded_grid = Icosphere::get(coded_level);
  const uint8_t* stream = view->stream;
  std::size_t stream_size = view->stream_available;
  // A mask at `stream`: its size (LEB128), its level, its flags; `stream` and `stream_size` then
  // describe the bytes after it. `required` ≥ 0: the only level the mask may have,
  // `required_name` says which; `above` ≥ 0: the level must be finer than it (a deferred hole
  // mask against the first).
  auto readMask = [&](const uint8_t*& stream, std::size_t& stream_size, const char* what, bool finer, int required,
                      const char* required_name, int& mask_level, int above = -1) -> Result<std::vector<uint8_t>> {
    std::size_t mask_size = 0, used = 0;
    for (int shift = 0;; shift += 7, ++used) {
      if (used >= stream_size) return Status(ErrorCode::kTruncated, std::string("cut inside the ") + what + ", before the first coefficient");
      if (shift > 28) return Status(ErrorCode::kCorruptStream, std::string(what) + ": size field longer than 5 bytes");
      mask_size |= std::size_t(stream[used] & 0x7F) << shift;
      if (!(stream[used] & 0x80)) break;
    }
    used += 2;  // the last size byte and the level
    if (stream_size < used + mask_size)
      return Status(ErrorCode::kTruncated, std::string("cut inside the ") + what + ", before the first coefficient");
    // Since 1.6 (and in 2.0) bit 7 of the level byte says which model codes the flags.
    const bool models = header.major >= 2 || header.minor >= 6;
    const MaskModel model = models && (stream[used - 1] & 0x80) ? MaskModel::kNeighbours : MaskModel::kEdgeEnds;
    mask_level = models ? stream[used - 1] & 0x7F : stream[used - 1];
    if (required >= 0 && mask_level != required)
      return Status(ErrorCode::kCorruptStream, std::string(what) + " level " + std::to_string(mask_level) + " is not " +
                                                   required_name + " " + std::to_string(required));
    if (required < 0 && (finer ? mask_level <= coded_level || mask_level > kMaxLevel : mask_level > coded_level))
      return Status(ErrorCode::kCorruptStream, std::string(what) + " level " + std::to_string(mask_level) + " is " +
                                                   (finer ? "not finer than" : "finer than") + " the grid level " +
                                                   std::to_string(coded_level));
    if (mask_level <= above)
      return Status(ErrorCode::kCorruptStream, std::string(what) + " level " + std::to_string(mask_level) +
                                                   " is not finer than the hole mask's " + std::to_string(above));
    if (Status s = withinLimit(mask_level, std::string("the ") + what + "'s grid"); !s.ok()) return s;
    Result<std::vector<uint8_t>> mask =
        decodeTrimMask(stream + used, mask_size, mask_level > coded_level ? *Icosphere::get(mask_level) : *coded_grid, mask_level, model);
    stream += used + mask_size;
    stream_size -= used + mask_size;
    return mask;
  };
  std::vector<uint8_t> trimmed, snapped, outliers;
  int mask_level = 0, snap_level = 0, outlier_level = 0;
  if (header.flags & kFlagTrimMask) {
    Result<std::vector<uint8_t>> mask = readMask(stream, stream_size, "hole mask", false, -1, "", mask_level);
    if (!mask.ok()) return mask.status();
    trimmed = std::move(*mask);
  }
  // The snap and outlier masks follow the hole mask (versions 1.3, 1.4) or, deferred (1.5), the
  // first P coefficient bytes; a prefix that ends before they do decodes those P bytes without them.
  std::vector<uint8_t> joined;  // deferred: the coefficient bytes on both sides of the masks
  std::vector<uint8_t> deferred_trimmed;  // the deferred hole mask (1.7), which replaces the first
  int deferred_level = 0;
  auto readLaterMasks = [&](const uint8_t*& at, std::size_t& left) -> Status {
    if (header.flags & kFlagDeferredTrimMask) {
      Result<std::vector<uint8_t>> mask = readMask(at, left, "deferred hole mask", false, -1, "", deferred_level,
                                                   (header.flags & kFlagTrimMask) ? mask_level : -1);
      if (!mask.ok()) return mask.status();
      deferred_trimmed = std::move(*mask);
    }
    if (header.flags & kFlagSnapMask) {
      // (The encoder's geometry-only trial files carry a snap mask too.)
      Result<std::vector<uint8_t>> mask =
          readMask(at, left, "snap mask", true, split ? color_level : -1, "the colour level", snap_level);
      if (!mask.ok()) return mask.status();
      snapped = std::move(*mask);
    }
    if (header.flags & kFlagOutlierMask) {
      Result<std::vector<uint8_t>> mask = readMask(at, left, "outlier mask", false, color_level, "the surface's level", outlier_level);
      if (!mask.ok()) return mask.status();
      if (!options.keep_outliers) outliers = std::move(*mask);
    }
    return Status();
  };
  if (header.flags & kFlagDeferredMasks) {
    if (stream_size < 4) return Status(ErrorCode::kTruncated, "cut before the first coefficient (inside the masks' offset)");
    const std::size_t p = loadU32(stream);
    stream += 4;
    stream_size -= 4;
    const uint8_t* at = stream + std::min(p, stream_size);
    std::size_t left = stream_size - std::min(p, stream_size);
    Status masks = p <= stream_size ? readLaterMasks(at, left) : Status(ErrorCode::kTruncated, "");
    if (!masks.ok() && masks.code() != ErrorCode::kTruncated) return masks;
    r.masks_cut = !masks.ok();
    if (r.masks_cut && !view->truncated)
      return Status(ErrorCode::kCorruptStream, "the deferred masks after coefficient byte " + std::to_string(p) +
                                                   " do not fit in the " + std::to_string(stream_size) + "-byte stream");
    if (r.masks_cut) {
      snapped.clear();
      outliers.clear();
      stream_size = std::min(p, stream_size);
    } else {
      if (!deferred_trimmed.empty()) {
        trimmed = std::move(deferred_trimmed);
        mask_level = deferred_level;
        r.hole_mask_deferred = true;
      }
      joined.assign(stream, stream + p);
      joined.insert(joined.end(), at, at + left);
      stream = joined.data();
      stream_size = joined.size();
    }
  } else if (Status masks = readLaterMasks(stream, stream_size); !masks.ok()) {
    return masks;
  }
  r.level = level;
  r.snapped_vertices = std::size_t(
      std::count(snapped.begin(), snapped.begin() + std::ptrdiff_t(std::min(snapped.size(), Icosphere::vertexCount(level))), 1));
  Result<ZerotreeDecoded> decoded = ZerotreeDecoded{};
  Result<ZerotreeDecoded> color = ZerotreeDecoded{};
  const CoefficientTree tree = buildCoefficientTree(*coded_grid);
  if (split) {
    std::vector<uint8_t> geometry_stream, color_stream;
    deinterleaveStreams(stream, stream_size, header.color_share, header.geometry_stream_bytes, header.color_stream_bytes,
                        geometry_stream, color_stream);
    r.geometry_stream_bytes = geometry_stream.size();
    r.color_stream_bytes = color_stream.size();
    decoded = decodeZerotree(geometry_stream.data(), geometry_stream.size(), tree, 3);
    // A prefix without the whole colour stream header decodes to the mean colour.
    const std::shared_ptr<const Icosphere> color_grid = Icosphere::get(color_level);
    const CoefficientTree color_tree = color_level == coded_level ? CoefficientTree{} : buildCoefficientTree(*color_grid);
    color = decodeZerotree(color_stream.data(), color_stream.size(), color_level == coded_level ? tree : color_tree, 3);
    if (!color.ok()) {
      if (color.status().code() != ErrorCode::kTruncated) return color.status();
      color = ZerotreeDecoded{Eigen::MatrixXd::Zero(Eigen::Index(Icosphere::vertexCount(color_level)), 3)};
    }
  } else {
    decoded = decodeZerotree(stream, stream_size, tree, channels);
  }
  if (!decoded.ok()) {
    if (decoded.status().code() == ErrorCode::kTruncated)
      return Status(ErrorCode::kTruncated, "cut before the first coefficient (" + decoded.status().message() + ")");
    return decoded.status();
  }
  r.complete = decoded->complete && (!split || color->complete);
  r.planes_completed = decoded->planes_completed;

  clock.begin("transform", 0.5);
  const bool local_frames = (header.flags & kFlagLocalFrames) != 0;
  // Refined above the coded level from a geometry-only file (its 3 channels a rotation of x, y, z),
  // the new vertices on edges that span a gap are dropped (butterflyRefine).
  // So are the vertices of the coded levels whose details were not received (uncodedGaps).
  std::vector<uint8_t> gaps;
  const bool find_gaps = !split && channels == 3 && !options.keep_gaps;
  Eigen::MatrixXd signal =
      synthesise(std::move(decoded->coefficients), coded_level, level, local_frames, snapped, find_gaps ? &gaps : nullptr);
  if (split) {
    const Eigen::MatrixXd color_signal = synthesise(std::move(color->coefficients), color_level, level, false);
    signal.conservativeResize(Eigen::NoChange, 6);
    signal.rightCols(3) = color_signal;
  }
  const Eigen::FullPivLU<Eigen::MatrixXd> basis_lu(header.kltBasis());
  if (!basis_lu.isInvertible()) return Status(ErrorCode::kCorruptStream, "the channel basis (KLT) is singular");
  signal = (signal * basis_lu.inverse()).rowwise() + headerMean(header);

  clock.begin("resurfel", 0.8);
  DecodedSurface out;
  SurfelSet& vertices = out.mesh.vertices;
  const std::size_t v = std::size_t(signal.rows());
  const Eigen::Vector3d center = header.center.cast<double>();
  vertices.position.resize(v);
  for (std::size_t i = 0; i < v; ++i)
    vertices.position[i] = center + double(header.scale) * signal.block<1, 3>(Eigen::Index(i), 0).transpose();
  // Only a stream no encoder writes (coefficients beyond any surface) decodes to a point that is not finite.
  for (const Eigen::Vector3d& p : vertices.position)
    if (!p.allFinite()) return Status(ErrorCode::kCorruptStream, "the stream decodes to a position that is not finite");
  if (header.layout & kLayoutColor) {
    vertices.color.resize(v);
    const double inv_weight = 1.0 / double(header.color_weight);
    for (std::size_t i = 0; i < v; ++i)
      vertices.color[i] =
          (signal.block<1, 3>(Eigen::Index(i), 3).transpose() * inv_weight).cwiseMax(0.0).cwiseMin(1.0).cast<float>();
  }
  // The icosphere triangles are counter-clockwise on the sphere; a map that mirrors the surface
  // as a whole turns them inward, which the sign of the enclosed volume reveals.
  const auto& triangles = Icosphere::get(level)->triangles(level);
  double volume = 0.0;
  for (const auto& t : triangles)
    volume += vertices.position[std::size_t(t[0])].dot(
        vertices.position[std::size_t(t[1])].cross(vertices.position[std::size_t(t[2])]));
  out.mesh.triangles.reserve(triangles.size());
  for (const auto& t : triangles) {
    if (volume >= 0.0)
      out.mesh.triangles.push_back({uint32_t(t[0]), uint32_t(t[1]), uint32_t(t[2])});
    else
      out.mesh.triangles.push_back({uint32_t(t[0]), uint32_t(t[2]), uint32_t(t[1])});
  }
  Result<SurfelSet> surfels = meshToSurfels(out.mesh);
  if (!surfels.ok()) return surfels.status();
  out.surfels = std::move(*surfels);
  const bool any_gap = std::find(gaps.begin(), gaps.end(), uint8_t(1)) != gaps.end();
  if (!trimmed.empty() || !outliers.empty() || any_gap) {
    // Normals and radii come from the whole grid mesh; then the trimmed vertices, the outliers
    // (those of the outlier mask's level that the decoded level has) and the gap vertices go.
    std::vector<uint8_t> kept = trimmed.empty() ? std::vector<uint8_t>(v, 1) : keptVertices(*Icosphere::get(level), mask_level, trimmed);
    r.trimmed_vertices = std::size_t(std::count(kept.begin(), kept.end(), 0));
    if (!trimmed.empty()) r.hole_mask_level = mask_level;
    for (std::size_t i = 0; i < std::min(v, outliers.size()); ++i)
      if (outliers[i] && kept[i]) {
        kept[i] = 0;
        ++r.outlier_vertices;
      }
    for (std::size_t i = 0; i < std::min(v, gaps.size()); ++i)
      if (gaps[i] && kept[i]) {
        kept[i] = 0;
        ++r.gap_vertices;
      }
    keepVertices(kept, out.surfels, out.mesh);
  }
  if (!options.mesh_splats) {
    clock.begin("splats", 0.9);
    if (Status s = fitSplatsToNeighbours(out.surfels); !s.ok()) return s;
  }
  capRadii(out.surfels.radius);
  clock.finish();
  return out;
}

}  // namespace surfelwave
