// Mapping a genus-0 surfel set onto the unit sphere (Darom et al. 2006, §3): farthest-point
// references with their geodesic rows, dense spherical MDS, the paper's mapping error (eq. 3),
// fold-over measures, and a fold-free alternative (beyond the paper).
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "surfelwave/geodesic.h"
#include "surfelwave/prep.h"
#include "surfelwave/status.h"
#include "surfelwave/surfel_set.h"

namespace surfelwave {

// n references chosen by farthest-point sampling on graph geodesics (Eldar et al. 1997), seeded
// by the surfel farthest from surfel 0; ties go to the lowest index. `distances` holds the n
// Dijkstra rows (n × N float32, row t = distances from indices[t]): no extra runs are needed.
struct ReferenceSet {
  std::vector<uint32_t> indices;  // n
  std::vector<float> distances;   // n × N, row-major, input units
  std::size_t guessed = 0;        // references whose row was run beside the one before (selectReferences)
  std::size_t surfelCount() const { return indices.empty() ? 0 : distances.size() / indices.size(); }
  const float* row(std::size_t t) const { return distances.data() + t * surfelCount(); }
};
// Cost: n Dijkstra runs, each source depending on the previous rows. With the surfels' positions
// (`positions`, one per graph vertex), two threads run most of them two at a time (a guess at the
// next source beside each run); the result is the same.
Result<ReferenceSet> selectReferences(const SurfelGraph& graph, std::size_t n,
                                      std::span<const Eigen::Vector3d> positions = {});

// Points on the unit sphere, one per surfel.
using SpherePoints = std::vector<Eigen::Vector3d>;

// The mapping error of eq. 3 with the normalisation of ALGORITHMS.md §4.3a: for every surfel i,
// eps_i = sqrt(mean over the sample surfels j != i of ((d_ij − δ_ij) / δ_ij)²), with d_ij the arc
// length on the unit sphere and δ_ij = g_ij / scale the graph geodesic in the solver's
// normalisation (pairs with δ = 0 skipped). `samples` surfels are drawn with a fixed seed and
// get their own exact graph distances (one Dijkstra each).
struct MappingError {
  std::vector<double> per_surfel;  // N
  double rms = 0.0;                // sqrt(mean eps_i²): the number comparable to the paper's tables
};
MappingError mappingError(const SurfelGraph& graph, const SpherePoints& sphere, double scale, std::size_t samples = 100,
                          uint64_t seed = 1);

// The fraction of surfels whose neighbourhood is mirrored on the sphere: the least-squares 2×2
// map from the surfel's tangent plane (its graph neighbours, projected) to the sphere's tangent
// plane at its image has the orientation opposite to the majority of surfels (a map mirrored as a
// whole is still one-to-one), with the sphere oriented outward and the surfel normals giving the
// surface orientation. `folded` receives the per-surfel mask. Needs normals.
double foldedFraction(const SurfelSet& surfels, const SurfelGraph& graph, const SpherePoints& sphere,
                      std::vector<uint8_t>* folded = nullptr);

// ---- Dense spherical MDS (the paper's five steps; src/mapping/spherical_mds.cpp) ----

// S_D of eq. 2: Σ_{t, j} (d(x_{ref t}, x_j) − g_tj / scale)² / Σ (g_tj / scale)², arcs on the unit sphere.
double sphericalStress(const ReferenceSet& refs, const SpherePoints& sphere, double scale);
// Its Riemannian gradient (each entry tangent at its point), N entries; written into `gradient`.
void sphericalStressGradient(const ReferenceSet& refs, const SpherePoints& sphere, double scale,
                             std::vector<Eigen::Vector3d>& gradient);

enum class GeodesicScale {
  kFarthestPair,        // A: max g = π
  kMedianEccentricity,  // B: median over references of their max g = π
  kFitted,              // D: the candidate in [0.6, 1.5]·A with the least reference stress whose map covers the sphere
};

struct StressStep {
  std::string step;  // "references", "initial", "separable", "relaxed", "restart"
  double stress = 0.0;
  double ms = 0.0;       // fold-free map: time since its start when the step ended
  int newton_steps = 0;  // fold-free map: Newton steps taken since its start
};

struct SphericalMdsOptions {
  GeodesicScale scale = GeodesicScale::kFitted;
  int starts = 4;             // step 1: random / classical-MDS starts, best kept
  int max_iterations = 200;   // CG iterations per solve
  bool relax_all = true;      // steps 4 and 5
  int relax_iterations = 10;  // CG iterations of step 4 and of step 5, each one or two O(n·N) passes
  uint64_t seed = 1;
  // Asked after step 3 with the map so far; true skips steps 4 and 5 (mapToSphere: a map folded
  // so widely that it will be rebuilt, not repaired).
  std::function<bool(const SpherePoints&)> skip_relaxation;
};

struct SphericalMdsReport {
  double scale = 0.0;     // ρ: δ = g / ρ
  double coverage = 0.0;  // fraction of the sphere within 2× mean reference spacing of a reference
  std::vector<StressStep> stress;
  double ms = 0.0;
};

// The paper's dense spherical MDS (§3): MDS of the references, Franke–Nielson-style start of every
// surfel, separable per-surfel least squares, joint relaxation, restart. Cost O(n·N) per sweep.
Result<SpherePoints> sphericalMds(const ReferenceSet& refs, const SphericalMdsOptions& options = {},
                                  SphericalMdsReport* report = nullptr);

// The baseline of the paper's Table 4: constrained spherical MDS of the references alone (n of
// 1000–5000), every other surfel interpolated from them.
Result<SpherePoints> baselineSphericalMds(const ReferenceSet& refs, const SphericalMdsOptions& options = {},
                                          SphericalMdsReport* report = nullptr);

// ---- Fold-free mapping (beyond the paper; src/mapping/fold_free.cpp) ----

// Called with a stage name and the fraction of the whole job done, from the calling thread.
using ProgressCallback = std::function<void(const std::string& stage, double fraction)>;

struct FoldFreeOptions {
  int max_iterations = 500;
  double barrier_weight = 0.01;  // μ of the conformality barrier μ log² q against the stress (larger: less anisotropic)
  // A relaxation stops when its energy falls by less than this relative amount over ten Newton
  // steps (the multilevel subset's, which every finer step starts from, at most 1e-5).
  double relax_stop = 1e-4;
  // The distance scale and the map minimise the relative stress jointly: after step 2 the
  // scale is refitted to the map (closed form) and the map relaxed again, while the scale moves
  // by more than 1 % (at most twice); a given map that is fold-free after the repair is relaxed
  // as a whole too. Lowers eq. 3 where the first scale was off (max-planck 0.148 → 0.135, lion
  // 0.208 → 0.185 at 100 references), but the codec does worse with such a map on max-planck
  // (README, Spherical mapping), so it is off by default.
  bool refit_scale = false;
  uint64_t seed = 1;
  // At the start of each long step ("relaxing a subset of K surfels", "untangling K surfels",
  // "relaxing K surfels"), with the fraction of the map's work done before it (typical shares).
  ProgressCallback progress;
};
struct FoldFreeReport {
  double folded_before = 0.0;
  double folded_after = 0.0;
  // The distance scale of the map returned: refitted to it when the map was built (step 2 of
  // foldFreeMap), the given one when a given map was only repaired.
  double scale = 0.0;
  std::vector<StressStep> stress;
  double ms = 0.0;
};
// Removes fold-overs from `sphere` (e.g. the output of sphericalMds) while keeping the distance
// distortion low, or builds a fold-free map from scratch when `sphere` is empty.
Result<SpherePoints> foldFreeMap(const SurfelSet& surfels, const SurfelGraph& graph, const ReferenceSet& refs,
                                 double scale, SpherePoints sphere, const FoldFreeOptions& options = {},
                                 FoldFreeReport* report = nullptr);

// Smooths a map at the scale of the surfel spacing without folding it (a departure from the
// paper). Each surfel's map point fits its own graph distances (spherical MDS, the stress of
// foldFreeMap), tied to its neighbours' by nothing or by the conformality barrier alone, and the
// untangling of foldFreeMap's multilevel path moves points by a penalty alone; the map is
// therefore rough at the spacing's scale, and the resampling reads the surface through it.
// `sweeps` Jacobi sweeps x_i ← (x_i + Σ_j w_ij x_j) / |…| with Σ_j w_ij x_j the value at p_i of the
// least-squares affine fit (in p_i's tangent plane) to the neighbours' map points, so that maps
// linear at that scale do not move; each sweep is undone wherever it would fold or degenerate a
// surfel (q ≤ 0) that was not, with that surfel's neighbours. Returns the moves undone.
std::size_t smoothSphereMap(const SurfelSet& surfels, const SurfelGraph& graph, int sweeps, SpherePoints& sphere);

// ---- The whole stage (src/mapping/map_to_sphere.cpp) ----


struct StageTime {
  std::string stage;
  double ms = 0.0;
};

struct MappingOptions {
  std::size_t references = 100;
  bool baseline = false;     // the paper's Table 4 baseline instead of the dense method
  bool remove_folds = true;  // foldFreeMap after the MDS
  double rebuild_folded = 0.01;  // an MDS map folded over more than this fraction is rebuilt, not repaired
  // With remove_folds, the MDS skips its relaxation (steps 4 and 5, about two thirds of its time)
  // when the separable map is folded over more than this multiple of rebuild_folded: on the shared
  // models the relaxation moved the folded fraction by at most 0.2 % of the surfels, or raised it.
  double skip_relaxation_factor = 3.0;
  SurfelGraphOptions graph;  // `components` is ignored: stray pieces are bridged, real pieces refused
  SphericalMdsOptions mds;
  FoldFreeOptions fold_free;
  // Sweeps of smoothSphereMap on the fold-free map; 0: none. Without remove_folds (the paper's
  // method) the map is not smoothed.
  int smoothing_sweeps = 15;
  // Surfels of eq. 3 (each one more Dijkstra run: 0.7 s of 134k surfels' 10 s map); 0: eq. 3 is
  // not measured and MappingReport::mapping_error_rms is NaN.
  std::size_t error_samples = 100;
  // The "topology" step (MappingReport::topology). false: the topology is computed only where the
  // map stays folded, as the evidence of why (in "measures").
  bool topology = true;
  // At the start of each step ("graph", "topology", "references", "spherical MDS", "fold-free map",
  // "smoothing", "measures"), with the fraction of the map's work done before it (typical shares,
  // not timed).
  ProgressCallback progress;
};

// The topology of surfels without faces, from a local Delaunay triangulation over the graph's
// edges: each surfel's Delaunay star on its tangent plane, the triangles all three corners agree
// on, one vertex per fan. Holes where stars disagree do not change the genus of largest_piece.
struct SurfelTopology {
  MeshTopology largest_piece;     // genus, χ, boundary loops of the triangulation's largest piece
  std::size_t pieces = 0;         // of the triangulation (triangles joined by corners)
  std::size_t triangles = 0;      // kept
  std::size_t split_surfels = 0;  // surfels whose kept triangles form more than one fan
  double coverage = 0.0;          // fraction of the surfels that are corners of the largest piece
  // The genus speaks for the surfels: the largest piece holds at least half of them.
  bool trusted() const { return largest_piece.genus >= 0 && coverage >= 0.5; }
};
SurfelTopology surfelTopology(const SurfelSet& surfels, const SurfelGraph& graph);
// "genus 1 (Euler characteristic 0, 0 boundary loops) on a local triangulation of 99.8 % of the surfels".
std::string describeSurfelTopology(const SurfelTopology& topology);

struct MappingReport {
  SurfelGraphReport graph;
  SurfelTopology topology;  // of the graph (see MappingOptions::topology)
  SphericalMdsReport mds;
  FoldFreeReport fold_free;
  std::size_t references = 0;
  double folded_fraction = 0.0;
  double mapping_error_rms = std::numeric_limits<double>::quiet_NaN();  // eq. 3; NaN: not measured
  double ms = 0.0;
  std::vector<StageTime> steps;  // the steps above, in order, with their times
};

struct SphereMap {
  SpherePoints sphere;  // N unit vectors
  MappingError error;   // eq. 3 per surfel and its RMS
  double scale = 0.0;   // δ = g / scale
};

// Graph, references, spherical MDS (dense or baseline), fold removal, and the quality measures.
// An input that falls apart into pieces is refused with kDisconnected, naming the pieces; stray
// pieces smaller than max(10, N/1000) surfels are bridged to the surface and counted in the report.
// Needs normals and radii (completeAttributes).
Result<SphereMap> mapToSphere(const SurfelSet& surfels, const MappingOptions& options = {},
                              MappingReport* report = nullptr);

}  // namespace surfelwave
