// Geodesic distances on surfel sets (Darom et al. 2006, §2): the extended spheres-of-influence
// graph, single-source shortest paths (binary heap or radix heap), shortest paths, many
// sources in parallel, and a refined mode that removes most of the graph's zig-zag error.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "surfelwave/status.h"
#include "surfelwave/surfel_set.h"

namespace surfelwave {

// Undirected graph in CSR form: the neighbours of i are targets[offsets[i] .. offsets[i+1]),
// sorted by index, with Euclidean edge lengths in `weights` (input units). Each undirected
// edge appears once in each direction.
struct SurfelGraph {
  std::vector<uint32_t> offsets;  // N + 1
  std::vector<uint32_t> targets;  // 2E
  std::vector<double> weights;    // 2E

  std::size_t vertexCount() const { return offsets.empty() ? 0 : offsets.size() - 1; }
  std::size_t edgeCount() const { return targets.size() / 2; }
  std::span<const uint32_t> neighbours(uint32_t i) const {
    return {targets.data() + offsets[i], targets.data() + offsets[i + 1]};
  }
};

enum class ComponentPolicy {
  kBridge,  // join components by their shortest connecting segments (Borůvka), and report it
  kError,   // fail with ErrorCode::kDisconnected
};

struct SurfelGraphOptions {
  double radius_scale = 1.0;        // sphere of influence radius = radius_scale × surfel radius
  double max_normal_angle_deg = 95.0;  // edges between surfels whose normals differ more are pruned
  ComponentPolicy components = ComponentPolicy::kBridge;
};

struct SurfelGraphReport {
  std::size_t edges = 0;              // undirected, after any bridging
  std::size_t pruned_by_normal = 0;   // sphere pairs rejected by the normal test
  std::size_t components = 0;         // connected components before bridging
  std::vector<std::size_t> component_sizes;  // largest first
  std::size_t bridges = 0;            // edges added to connect them
  double ms = 0.0;
};

// Edge (i, j) when |p_i − p_j| ≤ s·(r_i + r_j) and the angle between n_i and n_j is below the
// threshold (no normal test when the set has no normals). Needs radii. Cost: one k-d tree
// radius query per surfel, O(N log N + E); parallel over surfels, deterministic.
Result<SurfelGraph> buildSurfelGraph(const SurfelSet& surfels, const SurfelGraphOptions& options = {},
                                     SurfelGraphReport* report = nullptr);

// Connected components: label per vertex in [0, count), numbered by lowest member index.
std::vector<uint32_t> componentLabels(const SurfelGraph& graph, std::size_t* count = nullptr);

// kBuckets: Dial's buckets one shortest edge wide (no entry ever moves); used when the edge
// lengths span less than 4093×, else the radix heap. All give the same distances.
enum class QueueKind { kBinaryHeap, kRadixHeap, kBuckets };

// Single-source shortest paths on a SurfelGraph, reusing its buffers between runs (no allocation
// per run once warm). Not thread-safe: use one solver per thread.
class DijkstraSolver {
 public:
  explicit DijkstraSolver(const SurfelGraph& graph, QueueKind queue = QueueKind::kBuckets);
  ~DijkstraSolver();
  DijkstraSolver(DijkstraSolver&&) noexcept;
  DijkstraSolver& operator=(DijkstraSolver&&) noexcept;

  // Distances from `source` to every vertex (input units; +inf when unreachable).
  // Cost O(E + N log N) (heap), O(E + N·64) (radix heap) or O(E + D/δ) (buckets: D the largest
  // distance, δ the shortest edge).
  std::span<const double> run(uint32_t source);
  // The last run's distances and predecessor tree (predecessor of the source is itself).
  std::span<const double> distances() const;
  std::span<const uint32_t> predecessors() const;
  // Vertices from the last run's source to `target`, inclusive; empty when unreachable.
  std::vector<uint32_t> pathTo(uint32_t target) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Rows of distances from each source, as float32, row-major sources.size() × N, computed in
// parallel (OpenMP); bit-identical to running the sources one by one.
std::vector<float> distanceRows(const SurfelGraph& graph, std::span<const uint32_t> sources,
                                QueueKind queue = QueueKind::kBuckets);

// Refined geodesics (beyond the paper, whose §7 names this as future work): Dijkstra in which a
// vertex can also be reached through a triangle of its tangent-plane neighbour fan, by the
// point-source ("virtual source") update of fast marching: the triangle (a, b, v) is unfolded,
// the source is placed where circles of radii d_a, d_b around a and b meet, and v gets the
// straight-line distance when that line crosses the edge ab. Near exact on planes (the keys of
// one bucket of the queue are taken in any order, which leaves 4e-5 on a regular grid); on
// curved surfaces the error is that of the unfolding. Keeps its own copy of the graph, 48 bytes
// per directed edge.
struct RefinedGeodesicOptions {
  int fan_size = 10;  // neighbours (nearest first) forming each vertex's fan
};

class RefinedGeodesicSolver {
 public:
  // Needs normals. The graph must be built from the same surfels.
  RefinedGeodesicSolver(const SurfelSet& surfels, const SurfelGraph& graph, const RefinedGeodesicOptions& options = {});
  ~RefinedGeodesicSolver();
  RefinedGeodesicSolver(RefinedGeodesicSolver&&) noexcept;
  RefinedGeodesicSolver& operator=(RefinedGeodesicSolver&&) noexcept;

  std::span<const double> run(uint32_t source);
  std::span<const double> distances() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// A shortest path from `source` to `target` as 3-D points: the graph path, straightened on the
// surface when `refine` (points moved toward the chord of their neighbours and projected back
// onto the local tangent planes of the nearest surfels, until the length stops falling).
struct SurfacePath {
  std::vector<Eigen::Vector3d> points;
  double length = 0.0;
};
Result<SurfacePath> shortestPath(const SurfelSet& surfels, const SurfelGraph& graph, uint32_t source, uint32_t target,
                                 bool refine);

}  // namespace surfelwave
