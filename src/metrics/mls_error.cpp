// The MLS-based geometry error of Darom et al. 2006 §4.2 (eqs. 4–6, after Ochotta & Saupe 2004),
// with the "almost orthogonal" MLS projection of Alexa & Adamson 2004 recommended in
// ALGORITHMS.md §6.2: Gaussian weights θ(d) = exp(−d²/h²) over the samples within 3h,
//   a(x) = Σθ p_i / Σθ,  n(x) = normalize(Σθ n_i),  q ← r − [n(q)·(r − a(q))] n(q),
// iterated from q = r until q moves less than 1e-6·h, at most 20 times.
// Deliberate choices and departures:
// - Eq. 4 as the paper states it: a point a is first projected onto its own set's surface,
//   q = Π_A(a), and the distance is |q − Π_B(q)|. (ALGORITHMS.md §6.1 writes |a − Π_B(a)|, which is
//   biased by the distance between the samples and their own MLS surface: about h²/2R on a sphere of
//   radius R, so a set would not have zero error against itself.)
// - h = c · (mean distance from a sample to its 8 nearest other samples), c = 2, computed once per
//   sample. Both projections of a point a take it at the sample nearest a (a itself on its own
//   set), so that a foot point projects onto itself (Π_A(Π_A(a)) = Π_A(a)) and a set measured
//   against itself gives 0 up to the tolerance.
// - Only samples whose normal faces the same side as that sample's (n_i·n_s > 0) take part. Without
//   this, the two sides of a thin sheet (the Bunny's ears) cancel in n(x) and the iteration wanders.
// - The iteration is damped (step halved, down to 1/16) whenever a step is not shorter than the one
//   before, and also stops when the step predicted from the last contraction ratio, step·ρ/(1 − ρ),
//   is below the tolerance. A projection whose 3h neighbourhood is empty or whose weighted normals
//   cancel returns that sample (MlsError::isolated); one still moving after 20 iterations returns
//   its last iterate (MlsError::not_converged).
// - d_bb is the diagonal of the intersection of the two boxes, an empty axis counting 0; when the
//   boxes do not overlap at all the reference's diagonal is used and reported.
// Speed: samples are kept in Morton order. Short runs of that order that stay within h of their
// first sample share one k-d tree search of radius spread + 3.1·h; each projection filters its own
// samples (within 3.1·h, facing its side) into thread-local arrays and searches again only if the
// iterate moves more than 0.1·h from where it gathered, so that the neighbourhood is exactly "within
// 3h of q" at every iteration. The weights use a branch-free exp over four lanes at a time, compiled
// also for AVX2 (same operations in the same order, so the same bits as the baseline code).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <optional>
#include <string>
#include <utility>

#include "surfelwave/metrics.h"
#include "util/knn.h"
#include "util/morton.h"

// GCC notes that 32-byte vectors are passed differently with and without AVX; the functions that
// take them are always inlined, so no such call exists.
#pragma GCC diagnostic ignored "-Wpsabi"

// The projection is also compiled for AVX2 and picked at load time, where the toolchain can (GCC,
// x86-64 ELF); elsewhere the baseline code alone. Both give the same bits.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__ELF__)
#define SURFELWAVE_ALSO_AVX2 __attribute__((target_clones("avx2", "default")))
#else
#define SURFELWAVE_ALSO_AVX2
#endif

namespace surfelwave {
namespace {

constexpr std::size_t kSpacingNeighbours = 8;
constexpr int kMaxIterations = 20;
constexpr double kStopTolerance = 1e-6;  // × h
constexpr double kSupport = 3.0;         // × h
constexpr double kGatherMargin = 0.1;    // × h
constexpr double kMinRelaxation = 1.0 / 16.0;

// Four doubles processed together (GCC/Clang vector extensions; plain scalar code where the target
// has no SIMD). Lanes are summed in a fixed order, so results do not depend on the instruction set.
// The helpers taking or returning Lanes are always inlined: project() is compiled for several
// instruction sets, which pass 32-byte vectors differently.
constexpr std::size_t kLanes = 4;
using Lanes = double __attribute__((vector_size(kLanes * sizeof(double))));
using LaneBits = uint64_t __attribute__((vector_size(kLanes * sizeof(uint64_t))));

[[gnu::always_inline]] inline Lanes loadLanes(const double* p) {
  Lanes v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

[[gnu::always_inline]] inline double sumLanes(const Lanes& v) { return (v[0] + v[1]) + (v[2] + v[3]); }

// exp(x) lane by lane for −700 <= x <= 0, within 1 ulp of std::exp: x = k·ln2 + r with
// |r| <= ln2/2 (Cody–Waite), a degree-12 Taylor polynomial for e^r, 2^k built in the exponent bits.
// Plain arithmetic without branches or comparisons, so it vectorises where std::exp does not.
[[gnu::always_inline]] inline Lanes expNonPositive(const Lanes& x) {
  constexpr double kLog2e = 1.4426950408889634074, kRound = 0x1.8p52;
  constexpr double kLn2High = 6.93147180369123816490e-01, kLn2Low = 1.90821492927058770002e-10;
  const Lanes t = x * kLog2e + kRound;  // k in the low bits of t
  const Lanes k = t - kRound;
  const Lanes r = (x - k * kLn2High) - k * kLn2Low;
  Lanes p = Lanes{} + 1.0 / 479001600.0;
  for (double c : {1.0 / 39916800.0, 1.0 / 3628800.0, 1.0 / 362880.0, 1.0 / 40320.0, 1.0 / 5040.0, 1.0 / 720.0,
                   1.0 / 120.0, 1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0, 1.0})
    p = p * r + c;
  uint64_t round_bits;
  std::memcpy(&round_bits, &kRound, sizeof round_bits);
  const LaneBits scale = ((LaneBits)t - round_bits + 1023u) << 52;
  return p * (Lanes)scale;
}

// All ones in the lanes where a < b, for non-negative finite a and b (whose bit patterns order as
// the numbers do); integer arithmetic only, which every SIMD unit has.
[[gnu::always_inline]] inline LaneBits lessMask(const Lanes& a, double b) {
  uint64_t b_bits;
  std::memcpy(&b_bits, &b, sizeof b_bits);
  return LaneBits{} - (((LaneBits)a - b_bits) >> 63);
}

// One set's MLS surface: its samples in Morton order, a k-d tree over them and each sample's h.
// Not movable: the tree points at `position`.
class MlsSurface {
 public:
  MlsSurface(const SurfelSet& set, double factor) : order_(mortonOrder(set.position)) {
    const std::size_t n = set.size();
    position_.resize(n);
    normal_.resize(n);
    for (std::size_t k = 0; k < n; ++k) {
      position_[k] = set.position[order_[k]];
      normal_[k] = set.normal[order_[k]];
    }
    tree_.emplace(position_);

    spacing_h_.resize(n);
    const std::size_t k = std::min(kSpacingNeighbours + 1, n);  // with the sample itself
    const auto m = static_cast<std::ptrdiff_t>(n);
#pragma omp parallel
    {
      std::array<uint32_t, kSpacingNeighbours + 1> index{};
      std::array<double, kSpacingNeighbours + 1> dist2{};
#pragma omp for schedule(static)
      for (std::ptrdiff_t i = 0; i < m; ++i) {
        const std::size_t found = tree_->knn(position_[i], k, index.data(), dist2.data());
        double sum = 0.0;
        for (std::size_t a = 0; a < found; ++a) sum += std::sqrt(dist2[a]);
        spacing_h_[i] = factor * sum / static_cast<double>(found - 1);
      }
    }
    // Samples with 8 coincident copies have no spacing: give them the mean of the others.
    double sum = 0.0;
    std::size_t positive = 0;
    for (double h : spacing_h_)
      if (h > 0.0) {
        sum += h;
        ++positive;
      }
    valid_ = positive > 0;
    if (valid_ && positive < n)
      for (double& h : spacing_h_)
        if (!(h > 0.0)) h = sum / static_cast<double>(positive);
  }
  MlsSurface(const MlsSurface&) = delete;
  MlsSurface& operator=(const MlsSurface&) = delete;

  bool valid() const { return valid_; }  // false when all samples coincide
  std::size_t size() const { return position_.size(); }
  const Eigen::Vector3d& position(std::size_t k) const { return position_[k]; }
  const Eigen::Vector3d& normal(std::size_t k) const { return normal_[k]; }
  double bandwidth(std::size_t k) const { return spacing_h_[k]; }
  uint32_t originalIndex(std::size_t k) const { return order_[k]; }
  const PointKdTree& tree() const { return *tree_; }

  uint32_t nearest(const Eigen::Vector3d& x) const {
    uint32_t j = 0;
    double d2 = 0.0;
    tree_->knn(x, 1, &j, &d2);
    return j;
  }

 private:
  std::vector<uint32_t> order_;  // sorted position k holds original sample order_[k]
  std::vector<Eigen::Vector3d> position_, normal_;
  std::vector<double> spacing_h_;
  std::optional<PointKdTree> tree_;
  bool valid_ = false;
};

// Queries handled together: runs of the Morton order that stay within kChunkRadius·h of the run's
// first sample (at most kChunk of them), so that their neighbourhoods overlap and one k-d tree
// search serves them all.
constexpr std::size_t kChunk = 32;
constexpr double kChunkRadius = 1.0;
// A chunk search is used when its radius is at most this multiple of one query's: otherwise (a
// chunk across a jump of the Morton curve, or very uneven spacing) each query searches alone.
constexpr double kChunkGrowth = 1.6;

// The samples of `surface` within reach of a chunk of queries, relative to `centre`, as arrays.
struct ChunkCandidates {
  bool valid = false;
  const void* surface = nullptr;
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  std::vector<double> x, y, z, nx, ny, nz;
};

// Per-thread buffers: the raw search results, the current chunk, and the `count` samples of one
// projection (within (3 + margin)·h of `centre` and facing its side), relative to `centre`, padded
// to whole lanes. The arrays only grow, so steady state allocates nothing.
struct Workspace {
  std::vector<uint32_t> found;
  ChunkCandidates chunk;
  std::vector<double> px, py, pz, nx, ny, nz;
  std::size_t count = 0;
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();

  void reserveSamples(std::size_t m) {
    if (px.size() < m + kLanes)
      for (std::vector<double>* v : {&px, &py, &pz, &nx, &ny, &nz}) v->resize(m + kLanes);
  }
  // Writes sample `k` unconditionally; the caller advances k only for samples it keeps.
  void put(std::size_t k, double x, double y, double z, double n_x, double n_y, double n_z) {
    px[k] = x;
    py[k] = y;
    pz[k] = z;
    nx[k] = n_x;
    ny[k] = n_y;
    nz[k] = n_z;
  }
  // Pads the `kept` samples to whole lanes with samples outside every support (weight exactly 0,
  // exp argument above −700).
  void finish(std::size_t kept, const Eigen::Vector3d& gathered_at, double radius) {
    count = (kept + kLanes - 1) / kLanes * kLanes;
    for (std::size_t k = kept; k < count; ++k) put(k, 2.0 * radius, 2.0 * radius, 2.0 * radius, 0.0, 0.0, 0.0);
    centre = gathered_at;
  }
};

// nanoflann result set that appends the indices within a radius, reusing the caller's storage.
struct GatherResultSet {
  double radius2;
  std::vector<uint32_t>* out;
  std::size_t size() const { return out->size(); }
  bool full() const { return true; }
  double worstDist() const { return radius2; }
  bool addPoint(double dist2, uint32_t index) {
    if (dist2 < radius2) out->push_back(index);
    return true;
  }
};

// One projection's samples straight from the k-d tree.
void gatherFromTree(const MlsSurface& surface, const Eigen::Vector3d& centre, double radius,
                    const Eigen::Vector3d& facing, Workspace& ws) {
  ws.found.clear();
  GatherResultSet result{radius * radius, &ws.found};
  surface.tree().search(centre, result);
  ws.reserveSamples(ws.found.size());
  std::size_t kept = 0;
  for (const uint32_t index : ws.found) {
    const Eigen::Vector3d& n = surface.normal(index);
    const Eigen::Vector3d p = surface.position(index) - centre;
    ws.put(kept, p.x(), p.y(), p.z(), n.x(), n.y(), n.z());
    kept += n.dot(facing) > 0.0;
  }
  ws.finish(kept, centre, radius);
}

// One projection's samples filtered from the chunk's (which hold every sample within `radius`).
void gatherFromChunk(const Eigen::Vector3d& centre, double radius, const Eigen::Vector3d& facing, Workspace& ws) {
  const ChunkCandidates& c = ws.chunk;
  const Eigen::Vector3d o = centre - c.centre;
  const double radius2 = radius * radius;
  const std::size_t m = c.x.size();
  ws.reserveSamples(m);
  std::size_t kept = 0;
  for (std::size_t k = 0; k < m; ++k) {
    const double dx = c.x[k] - o.x(), dy = c.y[k] - o.y(), dz = c.z[k] - o.z();
    ws.put(kept, dx, dy, dz, c.nx[k], c.ny[k], c.nz[k]);
    const bool inside = dx * dx + dy * dy + dz * dz < radius2;
    const bool faces = c.nx[k] * facing.x() + c.ny[k] * facing.y() + c.nz[k] * facing.z() > 0.0;
    kept += inside & faces;
  }
  ws.finish(kept, centre, radius);
}

// Searches once for the `count` queries `points` with bandwidths `h`; leaves ws.chunk.valid false
// when they are too spread out for that to pay.
void gatherChunk(const MlsSurface& surface, const Eigen::Vector3d* points, const double* h, std::size_t count,
                 Workspace& ws) {
  ChunkCandidates& c = ws.chunk;
  Eigen::Vector3d low = points[0], high = points[0];
  double h_min = h[0], h_max = h[0];
  for (std::size_t i = 1; i < count; ++i) {
    low = low.cwiseMin(points[i]);
    high = high.cwiseMax(points[i]);
    h_min = std::min(h_min, h[i]);
    h_max = std::max(h_max, h[i]);
  }
  c.centre = 0.5 * (low + high);
  double spread = 0.0;
  for (std::size_t i = 0; i < count; ++i) spread = std::max(spread, (points[i] - c.centre).norm());
  const double radius = spread + (kSupport + kGatherMargin) * h_max;
  c.valid = radius <= kChunkGrowth * (kSupport + kGatherMargin) * h_min;
  c.surface = &surface;
  if (!c.valid) return;
  ws.found.clear();
  GatherResultSet result{radius * radius, &ws.found};
  surface.tree().search(c.centre, result);
  const std::size_t m = ws.found.size();
  for (std::vector<double>* v : {&c.x, &c.y, &c.z, &c.nx, &c.ny, &c.nz}) v->resize(m);
  for (std::size_t k = 0; k < m; ++k) {
    const Eigen::Vector3d p = surface.position(ws.found[k]) - c.centre;
    const Eigen::Vector3d& n = surface.normal(ws.found[k]);
    c.x[k] = p.x();
    c.y[k] = p.y();
    c.z[k] = p.z();
    c.nx[k] = n.x();
    c.ny[k] = n.y();
    c.nz[k] = n.z();
  }
}

struct Projection {
  Eigen::Vector3d point;
  bool converged = true;
  bool isolated = false;
};

// Π(r) on `surface`, with h, the facing side and the fallback taken from its sample `s`. The first
// gather comes from ws.chunk when that is valid (it must then cover r with this h).
SURFELWAVE_ALSO_AVX2
Projection project(const MlsSurface& surface, const Eigen::Vector3d& r, uint32_t s, Workspace& ws) {
  const double h = surface.bandwidth(s);
  const Eigen::Vector3d& facing = surface.normal(s);
  const double support2 = kSupport * kSupport * h * h;
  const double inv_h2 = 1.0 / (h * h);
  const double margin = kGatherMargin * h;
  const double tolerance2 = kStopTolerance * kStopTolerance * h * h;
  const double reach = (kSupport + kGatherMargin) * h;
  if (ws.chunk.valid && ws.chunk.surface == &surface)
    gatherFromChunk(r, reach, facing, ws);
  else
    gatherFromTree(surface, r, reach, facing, ws);
  Eigen::Vector3d q = r;
  double relaxation = 1.0, last_step2 = std::numeric_limits<double>::infinity();
  for (int iteration = 0; iteration < kMaxIterations; ++iteration) {
    if ((q - ws.centre).squaredNorm() > margin * margin) gatherFromTree(surface, q, reach, facing, ws);
    const Eigen::Vector3d qc = q - ws.centre;
    const double qx = qc.x(), qy = qc.y(), qz = qc.z();
    Lanes sw{}, sx{}, sy{}, sz{}, snx{}, sny{}, snz{};
    for (std::size_t k = 0; k < ws.count; k += kLanes) {
      const Lanes dx = loadLanes(&ws.px[k]) - qx, dy = loadLanes(&ws.py[k]) - qy, dz = loadLanes(&ws.pz[k]) - qz;
      const Lanes d2 = dx * dx + dy * dy + dz * dz;
      const Lanes w = (Lanes)((LaneBits)expNonPositive(d2 * -inv_h2) & lessMask(d2, support2));
      sw += w;
      sx += w * dx;
      sy += w * dy;
      sz += w * dz;
      snx += w * loadLanes(&ws.nx[k]);
      sny += w * loadLanes(&ws.ny[k]);
      snz += w * loadLanes(&ws.nz[k]);
    }
    const double weight = sumLanes(sw);
    const Eigen::Vector3d normal_sum(sumLanes(snx), sumLanes(sny), sumLanes(snz));
    const double length = normal_sum.norm();
    if (!(weight > 0.0) || !(length > 1e-9 * weight)) return {surface.position(s), true, true};
    const Eigen::Vector3d n = normal_sum / length;
    const Eigen::Vector3d a = q + Eigen::Vector3d(sumLanes(sx), sumLanes(sy), sumLanes(sz)) / weight;
    const Eigen::Vector3d next = r - n.dot(r - a) * n;
    const double step2 = (next - q).squaredNorm();
    if (step2 < tolerance2) return {next, true, false};
    // Linear convergence with ratio ρ < 1/2 leaves about step·ρ/(1 − ρ) to go: stop when that is
    // below the tolerance too (saves the confirming evaluation). Damp when steps stop shrinking.
    const double ratio = std::sqrt(step2 / last_step2);  // 0 on the first iteration
    if (iteration > 0 && relaxation == 1.0 && ratio < 0.5) {
      const double remaining = std::sqrt(step2) * ratio / (1.0 - ratio);
      if (remaining * remaining < tolerance2) return {next, true, false};
    }
    if (ratio >= 1.0) relaxation = std::max(kMinRelaxation, 0.5 * relaxation);
    last_step2 = step2;
    q += relaxation * (next - q);
  }
  return {q, false, false};
}

Status checkSurfaceSet(const SurfelSet& set, const char* which) {
  if (set.size() < 2)
    return Status(ErrorCode::kInvalidArgument, std::string("MLS error: the ") + which +
                                                   " set needs at least 2 points, has " + std::to_string(set.size()));
  if (!set.consistent())
    return Status(ErrorCode::kInvalidArgument,
                  std::string("MLS error: the ") + which + " set has attributes of the wrong length");
  if (!set.hasNormals())
    return Status(ErrorCode::kMissingProperty, std::string("MLS error: the ") + which + " set has no normals");
  return Status();
}

Status checkFactor(const MlsErrorOptions& options) {
  if (!(options.bandwidth_factor > 0.0) || !std::isfinite(options.bandwidth_factor))
    return Status(ErrorCode::kInvalidArgument, "MLS error: bandwidth_factor must be a positive number");
  return Status();
}

struct DirectedResult {
  double rms = 0.0;
  std::size_t not_converged = 0, isolated = 0;
};

// Each point of a set projected onto its own set's surface (the q = Π_own(a) of eq. 4), with the
// chunks of the Morton order that the projections share (they depend on the data only, so the
// work and its rounding are the same for any number of threads).
struct OwnFeet {
  std::vector<uint32_t> chunk_begin;  // chunk c is [chunk_begin[c], chunk_begin[c + 1])
  std::vector<Projection> feet;       // in the surface's sorted order
};

OwnFeet ownFeet(const MlsSurface& own) {
  const std::size_t n = own.size();
  OwnFeet out;
  for (std::size_t k = 0; k < n; ++k) {
    const uint32_t first = out.chunk_begin.empty() ? 0 : out.chunk_begin.back();
    if (out.chunk_begin.empty() || k - first == kChunk ||
        (own.position(k) - own.position(first)).norm() > kChunkRadius * own.bandwidth(first))
      out.chunk_begin.push_back(static_cast<uint32_t>(k));
  }
  const auto chunks = static_cast<std::ptrdiff_t>(out.chunk_begin.size());
  out.chunk_begin.push_back(static_cast<uint32_t>(n));
  out.feet.resize(n);
#pragma omp parallel
  {
    Workspace ws;
    std::array<Eigen::Vector3d, kChunk> points;
    std::array<double, kChunk> h{};
#pragma omp for schedule(dynamic, 4)
    for (std::ptrdiff_t chunk = 0; chunk < chunks; ++chunk) {
      const uint32_t begin = out.chunk_begin[chunk];
      const std::size_t count = out.chunk_begin[chunk + 1] - begin;
      for (std::size_t i = 0; i < count; ++i) {
        points[i] = own.position(begin + i);
        h[i] = own.bandwidth(begin + i);
      }
      gatherChunk(own, points.data(), h.data(), count, ws);
      for (std::size_t i = 0; i < count; ++i)
        out.feet[begin + i] = project(own, points[i], static_cast<uint32_t>(begin + i), ws);
    }
  }
  return out;
}

// d(A, B) of eq. 5 from A's own feet; per_point (in A's original order) receives eq. 4 for every
// point of A.
DirectedResult directedError(const MlsSurface& own, const OwnFeet& own_feet, const MlsSurface& other,
                             std::vector<double>& per_point) {
  const std::size_t n = own.size();
  per_point.assign(n, 0.0);
  std::size_t not_converged = 0, isolated = 0;
  const auto chunks = static_cast<std::ptrdiff_t>(own_feet.chunk_begin.size() - 1);
#pragma omp parallel reduction(+ : not_converged, isolated)
  {
    Workspace ws;
    std::array<Eigen::Vector3d, kChunk> points;
    std::array<double, kChunk> h{};
    std::array<uint32_t, kChunk> sample{};
#pragma omp for schedule(dynamic, 4)
    for (std::ptrdiff_t chunk = 0; chunk < chunks; ++chunk) {
      const uint32_t begin = own_feet.chunk_begin[chunk];
      const std::size_t count = own_feet.chunk_begin[chunk + 1] - begin;
      for (std::size_t i = 0; i < count; ++i) {
        sample[i] = other.nearest(own.position(begin + i));
        points[i] = own_feet.feet[begin + i].point;
        h[i] = other.bandwidth(sample[i]);
      }
      gatherChunk(other, points.data(), h.data(), count, ws);
      for (std::size_t i = 0; i < count; ++i) {
        const Projection& foot = own_feet.feet[begin + i];
        const Projection image = project(other, points[i], sample[i], ws);
        per_point[own.originalIndex(begin + i)] = (foot.point - image.point).norm();
        not_converged += !foot.converged + !image.converged;
        isolated += foot.isolated + image.isolated;
      }
    }
  }
  double sum = 0.0;
  for (double d : per_point) sum += d * d;
  return {std::sqrt(sum / static_cast<double>(n)), not_converged, isolated};
}

}  // namespace

struct MlsReference::Impl {
  BoundingBox box;
  std::unique_ptr<MlsSurface> surface;
  OwnFeet feet;
  MlsErrorOptions options;
};

Result<MlsReference> MlsReference::prepare(const SurfelSet& reference, const MlsErrorOptions& options) {
  if (Status s = checkSurfaceSet(reference, "reference"); !s.ok()) return s;
  if (Status s = checkFactor(options); !s.ok()) return s;
  MlsReference out;
  out.impl_ = std::make_unique<Impl>();
  out.impl_->box = boundingBox(reference.position);
  if (!(out.impl_->box.diagonal() > 0.0))
    return Status(ErrorCode::kInvalidArgument, "MLS error: all reference points coincide (d_bb = 0)");
  out.impl_->surface = std::make_unique<MlsSurface>(reference, options.bandwidth_factor);
  if (!out.impl_->surface->valid()) return Status(ErrorCode::kInvalidArgument, "MLS error: all reference points coincide");
  out.impl_->feet = ownFeet(*out.impl_->surface);
  out.impl_->options = options;
  return out;
}

MlsReference::MlsReference() = default;
MlsReference::~MlsReference() = default;
MlsReference::MlsReference(MlsReference&&) noexcept = default;
MlsReference& MlsReference::operator=(MlsReference&&) noexcept = default;

Result<MlsError> MlsReference::against(const SurfelSet& test) const {
  if (Status s = checkSurfaceSet(test, "test"); !s.ok()) return s;
  const Impl& ref = *impl_;
  MlsError e;
  const BoundingBox& a = ref.box;
  const BoundingBox b = boundingBox(test.position);
  const Eigen::Vector3d overlap = (a.max.cwiseMin(b.max) - a.min.cwiseMax(b.min)).cwiseMax(0.0);
  e.d_bb = overlap.norm();
  if (!(e.d_bb > 0.0)) {
    e.d_bb = a.diagonal();
    e.d_bb_from_reference = true;
  }
  const MlsSurface test_surface(test, ref.options.bandwidth_factor);
  if (!test_surface.valid()) return Status(ErrorCode::kInvalidArgument, "MLS error: all test points coincide");
  const OwnFeet test_feet = ownFeet(test_surface);
  const DirectedResult forward = directedError(*ref.surface, ref.feet, test_surface, e.per_point_ref);
  const DirectedResult backward = directedError(test_surface, test_feet, *ref.surface, e.per_point_test);
  e.ref_to_test = forward.rms;
  e.test_to_ref = backward.rms;
  e.e_rms = std::max(e.ref_to_test, e.test_to_ref) / e.d_bb;
  e.psnr = e.e_rms > 0.0 ? std::min(kPsnrCap, 20.0 * std::log10(1.0 / e.e_rms)) : kPsnrCap;
  e.not_converged = forward.not_converged + backward.not_converged;
  e.isolated = forward.isolated + backward.isolated;
  return e;
}

Result<MlsError> mlsError(const SurfelSet& reference, const SurfelSet& test, const MlsErrorOptions& options) {
  // Both sets before the options (prepare checks the reference and the options again, cheaply).
  if (Status s = checkSurfaceSet(reference, "reference"); !s.ok()) return s;
  if (Status s = checkSurfaceSet(test, "test"); !s.ok()) return s;
  Result<MlsReference> prepared = MlsReference::prepare(reference, options);
  if (!prepared.ok()) return prepared.status();
  return prepared->against(test);
}

Result<std::vector<Eigen::Vector3d>> mlsProject(const SurfelSet& surface, const std::vector<Eigen::Vector3d>& points,
                                                const MlsErrorOptions& options) {
  if (Status s = checkSurfaceSet(surface, "surface"); !s.ok()) return s;
  if (Status s = checkFactor(options); !s.ok()) return s;
  const MlsSurface mls(surface, options.bandwidth_factor);
  if (!mls.valid()) return Status(ErrorCode::kInvalidArgument, "MLS projection: all surface points coincide");
  std::vector<Eigen::Vector3d> projected(points.size());
  const auto m = static_cast<std::ptrdiff_t>(points.size());
#pragma omp parallel
  {
    Workspace ws;
#pragma omp for schedule(dynamic, 256)
    for (std::ptrdiff_t i = 0; i < m; ++i) {
      projected[i] = project(mls, points[i], mls.nearest(points[i]), ws).point;
    }
  }
  return projected;
}

}  // namespace surfelwave
