// compress / decompress: the whole codec (Darom et al. 2006, §4). Encoder: surfels → spherical
// map → icosphere grid signal → KLT → lifted butterfly wavelets → embedded zerotree stream in a
// .sfw container (docs/FORMAT.md). Decoder: any prefix of a .sfw → one surfel per grid vertex.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "surfelwave/io.h"
#include "surfelwave/mapping.h"
#include "surfelwave/status.h"
#include "surfelwave/surfel_set.h"

namespace surfelwave {

enum class DetailFrames { kAuto, kLocal, kXyz };

// What the level search (and the refinement hint) minimises over the decoded surface: kBalanced
// 2 ln E_RMS + ln D2 MSE, the geometric mean of the paper's measure and pc_error's; kD2 2 ln D2 MSE
// (for users who measure with pc_error: D2 rewards fewer, more accurate points, so it takes
// coarser grids, and its search codes every level from J down to 1; no MLS error is computed);
// kErms 4 ln E_RMS (the paper's measure alone). Each counts a dB of what it measures
// the same, so kLevelSearchStep keeps its meaning.
enum class Optimize { kBalanced, kD2, kErms };

// The level search's price of a finer grid level: it must lower the score 2 ln E_RMS + ln D2 MSE
// by this much per level to be chosen (5 % of E_RMS, or 0.43 dB of D2). Between two levels that
// score about alike, the coarser file's prefixes decode closer to the files of their size (its
// stream spends fewer bits on the finer level's coefficients and masks), and it decodes to a
// quarter of the surfels.
inline constexpr double kLevelSearchStep = 0.1;

struct CompressOptions {
  // The rate: a file of at most `bytes` bytes (0: no limit); when bits_per_surfel > 0 the limit is
  // floor(bits_per_surfel · N / 8) bytes instead. Without a limit the stream runs to `precision`.
  std::size_t bytes = 0;
  double bits_per_surfel = 0.0;
  // Instead of a size: the smallest file whose decoded surface has the paper's E_RMS (MLS error,
  // d_bb units, metrics.h) at most this, found by bisecting the size (about 10 decodes and
  // error evaluations). When even the full precision misses it, that file is returned and
  // CompressReport::max_error_met is false.
  double max_error = 0.0;
  double precision = 1e-7;  // finest coded threshold, in d_bb units (weighted domain)
  bool color = true;  // code the colour when the input has it
  // Colour is coded as a stream of its own beside the geometry's, the two interleaved so that any
  // prefix holds both (the paper's §6 "separate coding"). The colour of each grid vertex is taken
  // from the input surfels nearest to where the decoder puts that vertex at the target rate (as
  // point-cloud coders recolour their decoded geometry). color_share ≥ 0 (below 1) fixes the
  // fraction of the coefficient bytes that colour gets; < 0 chooses it per file: the share of a
  // ladder (0.03 … 0.8, always trying 0.1, 0.25 and 0.5) whose decoded file has the smallest
  //   D = D2 MSE / p² + color_importance · Y MSE
  // (pc_error: symmetric, nearest neighbours, p the input's bounding-box diagonal, Y of BT.709
  // colours in 0..1): five to seven trial files, each with its own DetailFrames::kAuto choice.
  double color_share = -1.0;
  double color_importance = 0.01;
  // The colour's grid is this many levels (0..2) finer than the geometry's (the decoder subdivides
  // the geometry to it, and gives 4× the surfels per level), never coarser than the first level
  // with more vertices than surfels. Unset (automatic): with the automatic split, where the colour
  // stream holds at least a bit per colour-grid vertex, the file is also coded with the colour one
  // level finer, and the lower split distortion is kept; else 0.
  std::optional<int> color_level_offset;
  // The snap mask's reach (FORMAT.md §3.3): refining the geometry to a finer colour grid, a new
  // vertex is snapped when it lies farther than this × the nearest surfel's radius off that
  // surfel's tangent plane (or farther than trim_factor × it from every surfel). Unset
  // (automatic): 0.5; with the automatic split, a file that sends a snap mask is also coded at
  // 2 (a smaller mask, more bytes for the streams) and the lower split distortion is kept.
  std::optional<double> snap_plane_factor;
  // The paper's joint coding instead (§4.1): x, y, z, r, g, b in one KLT and one stream, colour
  // (0..1) weighted by color_weight against geometry ÷ d_bb.
  bool joint_color = false;
  double color_weight = 0.1;
  // The grid level: J, the first level with more vertices than surfels, plus this. Unset: chosen
  // per file among J − 2, J − 1, J and J + 1 (J + 1 only when J beats both coarser ones, up to 8
  // grid vertices per surfel, grids of at most 200,000 vertices, inputs of at most 100,000
  // surfels) by coding the geometry at each, decoding it and keeping the smallest
  // 2 ln E_RMS + ln D2 MSE (the geometric mean of the paper's measure and pc_error's; `optimize`
  // can make it either alone) + kLevelSearchStep · level. Three or four trial files (more with the area warp); with
  // max_error, or without a rate, J. On the shared models a finer grid halves E_RMS where the map
  // is good (max-planck) and a coarser one gains D2 where it crushes thin parts (the bunny's ears,
  // the armadillo's limbs), at some cost in E_RMS.
  std::optional<int> level_offset;
  Optimize optimize = Optimize::kBalanced;
  // Send a coarse mask of the grid regions that lie in the input's holes (farther than
  // trim_factor × the nearest surfel's radius from every surfel); the decoder drops them.
  bool trim_holes = true;
  double trim_factor = 2.0;
  // Send a mask of the decoded vertices that lie far off the input (farther than trim_factor ×
  // the nearest surfel's radius from every surfel, or more than that radius off its tangent
  // plane: where the map crushed a part, a grid edge spans it); the decoder drops them. The
  // encoder decodes its file, flags those of them whose removal lowers D2 (most gain first, in a
  // mask of at most 1/32 of the budget), codes the file again with the mask and keeps that file
  // only where its distortion (D2, plus the weighted Y MSE with split colour) is lower.
  bool drop_outliers = true;
  // The refinement hint (format 1.8, a departure from the paper): with the automatic level, a
  // geometry-only file is decoded at its level and one level finer (butterfly refinement without
  // the gap vertices), and where the finer surface has the lower level-search score the file says
  // so, and the reference decoder outputs that level by default (DecompressOptions::level).
  bool refine_hint = true;
  // A map that stays folded on more than 1 % of the surfels (the surface is probably not genus 0)
  // is refused with kNotGenusZero; this codes it anyway.
  bool allow_folds = false;
  // Geometry details in local (normal, tangent, tangent) frames, the tangential parts with fewer
  // bits (ALGORITHMS.md §10.1), or in x, y, z (the paper). kAuto codes both and keeps the one
  // whose decoded surface and quarter prefix are closer to the input (the product of the two
  // D2 errors; a prefix's coarser surface makes local frames lose more).
  DetailFrames frames = DetailFrames::kAuto;
  MappingOptions mapping;
  // Measure the map's quality for the report, which nothing in the file depends on: eq. 3
  // (CompressReport::mapping.mapping_error_rms; mapping.error_samples more Dijkstra runs, 0.7 s of
  // 134k surfels' 12 s) and the grid's flipped triangles (flipped_grid_fraction; a nearest-surfel
  // query per grid triangle, 3.1 s at 1.28M surfels). Otherwise both are NaN.
  bool measure_map_quality = false;
  // A map computed before (e.g. by `surfelwave map`): one unit vector per surfel. Empty: compress
  // maps the surfels itself with `mapping`. The same map gives the same stream.
  SpherePoints sphere;
  // The density-equalising warp applied to the map before resampling (src/sphere/area_warp.h):
  // it gives the parts the map crushed more of the grid, evening out the surface area per sphere
  // area over distances up to this many radians. 0: the map as it is. Where the grid level is
  // searched (level_offset unset), the J grid is coded with and without the warp and the better
  // kept (one trial more); elsewhere the warped map is used.
  double area_warp = 0.2;
  // Each resampled grid vertex is moved along the mean normal of the input surfels nearest to it
  // onto their least-squares plane (src/sphere/cell_fit.h): a vertex stands for those surfels in
  // the decoded surface, and sampled on a curved surface it lies to one side of them. false: the
  // vertices as resampled (the paper).
  bool fit_cells = true;
  // At the start of each stage and of the map's steps ("map: fold-free map: …"), with the fraction
  // of the work done before it (typical shares: the map about 55 %, the level search 40 %), and
  // "done" at 1. From the calling thread.
  ProgressCallback progress;
};

struct CompressReport {
  std::size_t surfels_in = 0;
  int level = 0;
  std::size_t grid_vertices = 0;
  int channels = 0;
  MappingReport mapping;
  std::size_t resample_fallback = 0;  // grid vertices outside every Shepard radius
  std::size_t cell_fit_vertices = 0;  // grid vertices moved onto their cell's plane (fit_cells)
  double cell_fit_shift_dbb = 0.0;    // their RMS move, in units of the input's box diagonal
  bool local_frames = false;          // the geometry details were coded in local frames
  // Grid triangles facing against the surface when pulled back (NaN unless measure_map_quality or
  // the map is refused as folded).
  double flipped_grid_fraction = std::numeric_limits<double>::quiet_NaN();
  int area_warp_steps = 0;             // steps the warp took (0: no warp)
  int area_warp_halvings = 0;          // step halvings that kept every warp grid triangle positive
  bool area_warp_used = false;         // the file is coded on the warped map (the level search
                                       // codes the J grid with and without it and keeps the better)
  double area_spread_before = 0.0;     // log10 of the p90 / p10 of surface area per sphere area,
  double area_spread_after = 0.0;      // before and after the warp
  std::size_t trimmed_vertices = 0;   // grid vertices the decoder drops (holes of the input)
  std::size_t trim_mask_bytes = 0;    // their mask's bytes: at the stream's start, deferred, or a
                                      // coarse one at the start and this one deferred (FORMAT.md §3.1)
  std::size_t snapped_vertices = 0;   // colour-grid vertices above the grid level that the decoder's
  std::size_t snap_mask_bytes = 0;    // refinement snaps onto an edge end (FORMAT.md §3.3), their mask
  std::size_t outlier_vertices = 0;   // decoded vertices far off the input that the decoder drops
  std::size_t outlier_mask_bytes = 0; // (FORMAT.md §3.4), their mask
  std::size_t header_bytes = 0;
  std::size_t stream_bytes = 0;
  std::size_t bytes = 0;
  double bits_per_surfel = 0.0;
  int planes = 0;
  bool split_color = false;              // colour in a stream of its own
  int color_level = 0;                   // its grid level (the decoded surface's)
  double color_share = 0.0;              // its share of the coefficient bytes (as stored: a multiple of 2^-16)
  std::size_t geometry_stream_bytes = 0; // bytes of each stream in the file
  std::size_t color_stream_bytes = 0;
  int level_trials = 0;                  // grid levels tried by the automatic level choice
  bool refine = false;                   // the file asks for one level of refinement (refine_hint)
  int split_trials = 0;                  // shares tried by the automatic split
  double split_distortion = 0.0;         // D of the chosen share (automatic split only)
  double geometry_d2_loss_db = 0.0;      // colour grid finer than the geometry's: how far the
                                         // refined surface's D2 lies below that of the geometry
                                         // grid decoded alone, dB (0: the decoded surface is that grid)
  double e_rms = 0.0;           // with max_error: E_RMS of the returned file
  bool max_error_met = false;   // with max_error: e_rms ≤ max_error
  int rate_search_steps = 0;    // with max_error: files decoded and measured
  std::vector<StageTime> stages;
};

// Needs one connected genus-0 surface (kDisconnected or kNotGenusZero otherwise, with the
// evidence in the message); estimates missing normals and radii.
Result<std::vector<uint8_t>> compress(const SurfelSet& surfels, const CompressOptions& options = {},
                                      CompressReport* report = nullptr);

struct DecompressOptions {
  std::size_t max_bytes = std::numeric_limits<std::size_t>::max();  // decode only this prefix of the file
  // Output grid level; above the coded level the surface is refined by butterfly subdivision,
  // below it the coded level's surface is put out at that level's vertices.
  // −1: the coded level, or one above it where the file asks for that (CompressOptions::refine_hint).
  int level = -1;
  bool keep_outliers = false;  // keep the vertices of the outlier mask (FORMAT.md §3.4)
  // Geometry-only file: keep the vertices on grid edges that span a gap (DecompressReport::gap_vertices),
  // at the butterfly's positions.
  bool keep_gaps = false;
  // Normals and radii as the grid mesh gives them (normal of the incident triangles, radius from the
  // longest incident edge). Default: fitted to the nearest decoded points (fitSplatsToNeighbours),
  // so that triangles spanning a crushed part do not stand splats edge-on or over the surface.
  bool mesh_splats = false;
  // Refuse (kCountTooLarge), before building it, any grid of more vertices than this: the coded,
  // colour and output grids and those of the masks. A file's header sets them, up to level 10
  // (10,485,762 vertices); a server decoding files it does not trust bounds its work here.
  std::size_t max_surfels = std::numeric_limits<std::size_t>::max();
};

struct DecompressReport {
  int format_major = 0, format_minor = 0;  // the file's format version (docs/FORMAT.md)
  int coded_level = 0;
  int level = 0;
  bool color = false;             // the file codes colour
  bool split_color = false;       // in a stream of its own (else jointly, the paper's §4.1)
  double color_share = 0.0;       // with split colour: the fraction of the stream bytes that are colour's
  int color_level = 0;            // with split colour: the colour's grid level (≥ coded_level)
  bool local_frames = false;      // geometry details in local frames (else x, y, z)
  std::size_t surfels_in = 0;       // of the original input, as the header says
  std::size_t bytes_read = 0;       // of the file, header included
  bool truncated = false;           // the stream was cut: a coarser surface, the checksum not verified
  bool masks_cut = false;           // cut before its deferred masks end: decoded without them (with the
                                    // hole mask at the stream's start, if any, where one was deferred)
  bool complete = false;            // every coded bit-plane was decoded
  int planes_completed = 0;
  std::size_t geometry_stream_bytes = 0;  // with split colour: bytes of each stream decoded
  std::size_t color_stream_bytes = 0;
  std::size_t trimmed_vertices = 0;  // grid vertices dropped by the hole mask
  int hole_mask_level = -1;          // the level of the hole mask applied (−1: none)
  bool hole_mask_deferred = false;   // it is the deferred one (FORMAT.md §3.1), not one at the stream's start
  std::size_t outlier_vertices = 0;  // and by the outlier mask (not counting those the hole mask drops)
  std::size_t snapped_vertices = 0;  // refined vertices the snap mask puts on an edge end
  // Geometry-only file: vertices dropped because their grid edge spans a gap (longer than twice the
  // median edge of its level; the butterfly's midpoint lies off the surface), new ones of a
  // refinement above the coded level, and within it those whose details were not received, on
  // a level where most such long-edge vertices were not (docs/FORMAT.md §2). Not counting those
  // the masks drop.
  std::size_t gap_vertices = 0;
  std::vector<StageTime> stages;
};

struct DecodedSurface {
  SurfelSet surfels;  // one per kept grid vertex: position, normal (from the grid mesh), radius, colour if coded
  Mesh mesh;          // the same vertices with the icosphere triangles among them, oriented outward
};

Result<DecodedSurface> decompress(const uint8_t* data, std::size_t size, const DecompressOptions& options = {},
                                  DecompressReport* report = nullptr);

}  // namespace surfelwave
